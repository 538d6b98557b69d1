# yaml-language-server: $schema=schema.json
# The maze of maze_di.yaml for a robot whose acceleration saturates at 0.85 m/s^2 per axis.
# Every edge's optimal control must stay within control_bounds for its whole duration (checked
# exactly: for the double integrator u(t) is affine in t). With R = I a rest-to-rest connection
# peaks at exactly |u| = 1 whatever its length, so these limits keep only the rest-to-rest
# edges within 13 degrees of a diagonal: the plan keeps moving, and costs more than maze_di's.
# More samples than maze_di, as most Near edges are rejected.
name: maze_di_limited
system:
  A: [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]
  B: [[0, 0], [0, 0], [1, 0], [0, 1]]
  c: [0, 0, 0, 0]
  R: [[1, 0], [0, 1]]
state_names: [x, y, vx, vy]
control_names: [ax, ay]
state_bounds: {lower: [0, 0, -1, -1], upper: [1, 1, 1, 1]}
control_bounds: {lower: [-0.85, -0.85], upper: [0.85, 0.85]}
workspace:
  position_indices: [0, 1]
  obstacles:          # touching counts as collision
    - box: [0.0, 0.3, 0.6, 0.35]
    - box: [0.4, 0.6, 1.0, 0.65]
    - box: [0.2, 0.8, 0.25, 1.0]
start: [0.1, 0.1, 0, 0]
goal:
  center: [0.9, 0.9, 0, 0]
  radius: 0.05
planner:
  algorithm: dfmt
  connection: optimal
  tau: 0.5
  samples: 4000
  eta: 0.5
  radius: null
  seed: 0
  sampler: uniform
