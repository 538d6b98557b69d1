# yaml-language-server: $schema=schema.json
# A 1 kg quadrotor (the 10-state hover linearisation: position, velocity, roll, pitch and their
# rates; controls: total thrust [N], roll and pitch torques [N·m]) crosses a 5 × 5 × 3 m room
# around a partition wall and past a cabinet, from hover to hover. Bounds a small indoor drone
# keeps: 2 m/s horizontally, 1 m/s vertically, 0.4 rad (23°) of tilt, 2 rad/s of tilt rate.
# Thrust is cheap against torque (r), so the cost buys time with tilt; hovering still costs
# 0.96 per second (9.81 N of thrust). Solves reliably from N = 1000 (README, "Performance").
name: quadrotor_room
system:
  preset: quadrotor
  r: [[0.01, 0, 0], [0, 100, 0], [0, 0, 100]]
state_bounds:
  lower: [0, 0, 0, -2, -2, -1, -0.4, -0.4, -2, -2]
  upper: [5, 5, 3, 2, 2, 1, 0.4, 0.4, 2, 2]
workspace:
  position_indices: [0, 1, 2]
  obstacles:
    - box: [2.3, 0.0, 0.0, 2.7, 3.2, 3.0]     # the partition: pass it at y > 3.2
    - box: [3.4, 2.4, 0.0, 4.0, 3.0, 2.2]     # a cabinet behind it
start: [0.8, 0.8, 1.2, 0, 0, 0, 0, 0, 0, 0]
goal:                                          # back in hover (within 0.6 in the full state)
  center: [4.2, 1.0, 1.2, 0, 0, 0, 0, 0, 0, 0]
  radius: 0.6
planner:
  algorithm: dfmt
  samples: 1000
