# The paper's Table II search for the factor graph ("Ours"), scaled down: 24 parameter sets
# around Table II, about 10 s on 2 cores. Run it:
#   mrcap sweep examples/sweeps/table2-fg.yaml --out sweeps/table2-fg
#
# The paper searched every method's parameters exhaustively (20,580 sets in all; its
# supplementary with the grids is not public) and accepted a set when the distance to goal
# stayed below 0.06 m and the optimisation time within 80 ms, on Exp 1 in the pure
# simulation. Table II gives covariances; the planner takes standard deviations, so every
# value here is σ = √variance: Table II's 1e-1 is σ = 0.316 (docs/design-notes.md, "Noise
# values are standard deviations"). `times` scales the (x, y, θ) shape of a triple, e.g.
# Table II's state (1 m², 1 m², 0.2 rad²) × 1e-1.
#
# Full grid (6,000 sets, about 3 min on 2 cores): replace each swept entry by its `full:` line.
name: table2-fg
method: fg
world: kinematic
scenarios: [paper-exp1]     # the paper's Exp 1: (-2, 0) -> (7, 0), five point obstacles
seeds: 1                    # the pure simulation is deterministic; more seeds repeat the timing
sampler: grid
parameters:
  planner:
    # σ of the state prior; Table II: variance (1, 1, 0.2) x 1e-1
    sigma_state: {times: [1, 1, 0.4472136], values: [0.1, 0.316227766, 1.0]}
    # full: {times: [1, 1, 0.4472136], logspace: [0.0316227766, 3.16227766, 5]}
    # σ of the terminal anchor; Table II: as the state. The authors' code: 1e-3 (exact goal)
    sigma_anchor: {times: [1, 1, 0.4472136], values: [0.001, 0.316227766]}
    # full: {times: [1, 1, 0.4472136], logspace: [0.001, 3.16227766, 5]}
    # σ of the obstacle hinge; Table II: variance 0.01
    sigma_obstacle: [0.0316227766, 0.1]
    # full: {logspace: [0.01, 0.316227766, 4]}
    # LM relative, absolute and error tolerance; Table II: 1e-2 each; the code: 0.1
    tolerance: {fields: [relative_error_tol, absolute_error_tol, error_tol], values: [0.01, 0.1]}
    # full: {fields: [relative_error_tol, absolute_error_tol, error_tol], values: [0.001, 0.01, 0.1]}
    # Fixed at Table II here; in the full grid swept too:
    # σ of the control prior; Table II: variance (1, 1) x 1e-1 (θ rate: the code's 0.01)
    sigma_control: {times: [1, 1, 0.0316227766], values: [0.316227766]}
    # full: {times: [1, 1, 0.0316227766], logspace: [0.1, 1.0, 5]}
    # σ of the motion residual; Table II: variance 1e-4
    sigma_motion: {times: [1, 1], values: [0.01]}
    # full: {times: [1, 1], logspace: [0.001, 0.0316227766, 4]}
accept:                     # every rule on every run of a parameter set
  distance_to_goal_m: "< 0.06"        # the paper's
  optimization_time_s: "<= 0.080"     # the paper's: the whole k-loop of one run
  collision: "== false"               # beyond the paper: Table I's "obstacle free"
objective: {metric: avg_deviation_m, mode: min}
plot: {x: optimization_time_s, y: distance_to_goal_m}
