# yaml-language-server: $schema=schema.json
# A long corridor: the 2-D double integrator in a 2 × 1 serpentine of four lanes joined by
# three U-turns, from the bottom lane's left end to the top lane's left end (about 7.5 units of
# corridor, at most unit speed). Start and goal are far apart: the comparison problem for the
# bidirectional planner (algorithm: bdfmt).
name: corridor_di
system: {preset: double_integrator, dim: 2}
state_bounds: {lower: [0, 0, -1, -1], upper: [2, 1, 1, 1]}
workspace:
  position_indices: [0, 1]
  obstacles:            # walls 0.04 thick; lanes 0.22 wide; 0.2 wide gaps at alternate ends
    - box: [0.0, 0.22, 1.8, 0.26]
    - box: [0.2, 0.48, 2.0, 0.52]
    - box: [0.0, 0.74, 1.8, 0.78]
start: [0.1, 0.11, 0, 0]
goal:
  center: [0.1, 0.89, 0, 0]
  radius: 0.05
planner:
  samples: 2000
  seed: 0
