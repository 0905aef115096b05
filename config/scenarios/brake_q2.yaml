# Brake protocol (METHOD.md section 2): q1, q2, q3 move at -20, -30, +10 deg/s
# (from 2.5 s to 3.5 s) into unilateral software brakes at q1 = -5, q2 = 15,
# q3 = 2 deg. 0.5-2.5 s is contact-free (camera calibration, thresholds).
name: brake_q2
description: iiwa, three joints driven into unilateral software brakes
robot: iiwa
duration_s: 5.0
seed: 2
home_deg: [0, 20, 0, -60, 0, 50, 0]
trajectory:
  type: waypoints
  times_s: [2.0, 3.0]
  joints_deg: [[0, 20, 0, -60, 0, 50, 0], [-20, -10, 10, -60, 0, 50, 0]]
controller: {mode: open_loop}
environment:
  brakes:
    - {joint: 1, angle_deg: -5, kind: unilateral, from_s: 0.0}
    - {joint: 2, angle_deg: 15, kind: unilateral, from_s: 0.0}
    - {joint: 3, angle_deg: 2, kind: unilateral, from_s: 0.0}
