# Projected inverse dynamics on the camera estimates (METHOD.md section 4,
# the live graph): the iiwa with a spherical wiping tip traces a circle on a
# table. Torque commands at 100 Hz from the vision estimates; the controller
# knows the table's normal (constraint_normal), projects its torques with
# P = I - Jc^+ Jc and adds tau_C so the tip presses with 2 N (leaning the
# arm's weight on the tip is not stable on 30 Hz estimates: see
# visarm_core/torque_control.py). Friction 0.3: a real table (it also damps
# the tip's sliding).
name: wipe_table
description: iiwa_wiper wipes a circle on a table under projected inverse dynamics, on estimates
robot: iiwa_wiper
duration_s: 9.0
seed: 6
home_deg: [0, 20, 0, -60, 0, 50, 0]   # the default home: the tip sphere rests on the table
home_hold_s: 1.0
cameras:                              # two views: the wrist is seen well enough for torque control
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6],
     dropouts: [{from_s: 5.0, to_s: 5.4}]}   # safety: stale estimates -> position hold, then resume
  - {name: cam1, position: [0.0, 1.5, 1.4], look_at: [0.25, 0.0, 0.6],
     dropouts: [{from_s: 5.0, to_s: 5.4}]}
trajectory:
  type: circle
  center: [0.5863, 0.0, 0.7329]
  radius_m: 0.06
  normal: [0, 0, 1]
  period_s: 6.0
  approach_s: 0.5
controller:
  mode: projected_id
  task: pose
  constraint_normal: [0, 0, 1]
  contact_force_n: 2
environment:
  surfaces: [{point: [0.5863, 0.0, 0.7179], normal: [0, 0, 1], size_m: 0.3, friction: 0.3}]
