# my-slalom: the paper's Exp 1 slalom as a scenario file (SI units: m, kg, s, rad).
#   mrcap simulate examples/my-slalom.yaml --world kinematic --json out.json --png out.png
#   mrcap simulate examples/my-slalom.yaml --world physics --policy mpc-c --json out.json
# Keys: see README, "Scenario files"; `mrcap scenario dump exp1` writes a preset this way.
name: my-slalom
start: [-2.0, 0.0, 0.0]        # x [m], y [m], heading [rad]
goal: [7.0, 0.0, 0.0]
obstacles: [[1.0, 0.4], [2.0, -0.4]]   # centres [m]; an optional third value is the radius [m]
robots:
  count: 4
  formation: [[0.6, 0.785398], [0.6, 2.356194], [0.6, 3.926991], [0.6, 5.497787]]  # (R_i [m], psi_i [rad]); or a named formation
planner: {N: 20, Ts: 8.0}       # any planner parameter may be given here
disturbance: {step: 3, dx: 0.0, dy: 0.4}   # pure simulation: after the motion of that step; physics: also `time` [s]
