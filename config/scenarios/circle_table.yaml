# The end effector traces a horizontal circle that dips below a table top at
# z = 0.45 m: the table (a real collision body) flattens one side.
name: circle_table
description: iiwa end-effector circle cut by a table
robot: iiwa
duration_s: 8.0
seed: 5
home_deg: [0, 30, 0, -80, 0, 60, 0]
trajectory:
  type: circle
  center: [0.55, 0.0, 0.50]
  radius_m: 0.10
  normal: [0, 1, 0]
  period_s: 6.0
  approach_s: 1.0
controller: {mode: open_loop}
environment:
  surfaces: [{point: [0.55, 0.0, 0.43], normal: [0, 0, 1], size_m: 0.6}]
