# The paper's Table II search for MPC-C (motion model and obstacles as constraints; G =
# NLopt AUGLAG), scaled down: 18 parameter sets around Table II, about 10 s on 2 cores.
#   mrcap sweep examples/sweeps/table2-mpc-c.yaml --out sweeps/table2-mpc-c
#
# Table II's MPC columns are weights (inverse squared units): state 1 m⁻², terminal 1e3 m⁻²,
# control 1e-3 m⁻²s², tolerances 1e-4; horizon 2 steps, within 2000 evaluations (the rest is
# a reconstruction: docs/design-notes.md, "MPC baselines are a reconstruction").
# The acceptance rule is the paper's (distance to goal < 0.06 m, optimisation time <= 80 ms)
# on Exp 1 in the pure simulation. Any MPCParams field can be swept (not N, Ts or the radii,
# which follow the factor graph's: set them under `planner`).
#
# Full grid (375 sets, about 30 s on 2 cores): replace each swept entry by its `full:` line.
name: table2-mpc-c
method: mpc-c:g             # mpc-c:gf for COBYLA
world: kinematic
scenarios: [paper-exp1]
seeds: 1
sampler: grid
parameters:
  mpc:
    w_state: [0.1, 1.0, 10.0]               # m⁻²; Table II: 1
    # full: {logspace: [0.01, 100.0, 5]}
    w_terminal: [100.0, 1000.0, 10000.0]    # m⁻²; Table II: 1e3
    # full: {logspace: [1.0, 10000.0, 5]}
    w_control: [0.001, 0.01]                # m⁻² s²; Table II: 1e-3
    # full: {logspace: [0.0001, 1.0, 5]}
    # Table II: 1e-4 each (relative -> ftol_rel, absolute -> ftol_abs, error -> constraint tol)
    tolerance: {fields: [relative_tol, absolute_tol, error_tol], values: [0.0001]}
    # full: {fields: [relative_tol, absolute_tol, error_tol], values: [0.00001, 0.0001, 0.001]}
    horizon: 2                              # steps, the paper's
    max_evaluations: 2000                   # the paper's "within 2000 iterations"
accept:
  distance_to_goal_m: "< 0.06"
  optimization_time_s: "<= 0.080"
  collision: "== false"                     # beyond the paper: Table I's "obstacle free"
objective: {metric: avg_deviation_m, mode: min}
