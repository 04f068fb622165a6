# The paper's Table II search for MPC-P (motion model and obstacles as penalties; G = NLopt
# AUGLAG), scaled down: 18 parameter sets around Table II, about 5 s on 2 cores.
#   mrcap sweep examples/sweeps/table2-mpc-p.yaml --out sweeps/table2-mpc-p
#
# Table II's MPC-P weights: state 1 m⁻², terminal 1 m⁻², control 1 m⁻²s², motion model
# 0.1 m⁻², obstacle 1; tolerances 1e-2; horizon 2 steps, within 2000 evaluations (the rest is
# a reconstruction: docs/design-notes.md, "MPC baselines are a reconstruction").
# The acceptance rule is the paper's, on Exp 1 in the pure simulation.
#
# Full grid (6,000 sets, about 3 min on 2 cores): replace each swept entry by its `full:` line.
name: table2-mpc-p
method: mpc-p:g             # mpc-p:gf for COBYLA
world: kinematic
scenarios: [paper-exp1]
seeds: 1
sampler: grid
parameters:
  mpc:
    w_motion: [0.1, 1.0, 10.0]              # m⁻²; Table II: 0.1
    # full: {logspace: [0.01, 10.0, 4]}
    w_obstacle: [0.1, 1.0, 10.0]            # Table II: 1
    # full: {logspace: [0.01, 10.0, 4]}
    w_control: [0.1, 1.0]                   # m⁻² s²; Table II: 1
    # full: {logspace: [0.01, 100.0, 5]}
    w_state: [1.0]                          # m⁻²; Table II: 1
    # full: {logspace: [0.01, 100.0, 5]}
    w_terminal: [1.0]                       # m⁻²; Table II: 1
    # full: {logspace: [0.01, 100.0, 5]}
    # Table II: 1e-2 each (relative -> ftol_rel, absolute -> ftol_abs, error -> stopval)
    tolerance: {fields: [relative_tol, absolute_tol, error_tol], values: [0.01]}
    # full: {fields: [relative_tol, absolute_tol, error_tol], values: [0.001, 0.01, 0.1]}
    horizon: 2
    max_evaluations: 2000
accept:
  distance_to_goal_m: "< 0.06"
  optimization_time_s: "<= 0.080"
  collision: "== false"                     # beyond the paper: Table I's "obstacle free"
objective: {metric: avg_deviation_m, mode: min}
