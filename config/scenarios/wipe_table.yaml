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
# The six-plate single-view layout (config/markers/iiwa_single_view.yaml) with the flange plate
# (id 3) 7 cm higher up the wrist axis: at its default height it dips to the table top while the
# tip wipes, and was lost in both views whenever the wrist rolled a few degrees (the controller
# then held, blind, for good: task RMS 65 mm; with this plate no joint went blind and the task
# RMS was 13 mm).
markers:
  - {id: 0, link: lbr_iiwa_link_2, size_m: 0.08, xyz: [-0.0386, 0.1144, 0.1245], rpy: [-0.3715, -0.5918, -0.3491]}
  - {id: 1, link: lbr_iiwa_link_4, size_m: 0.08, xyz: [-0.0152, 0.1335, -0.088], rpy: [2.9506, 0.4758, -1.7453]}
  - {id: 2, link: lbr_iiwa_link_6, size_m: 0.08, xyz: [0.034, 0.0124, 0.1005], rpy: [-0.1743, -0.2988, -2.2689]}
  - {id: 3, link: lbr_iiwa_link_7, size_m: 0.08, xyz: [-0.0542, 0.1601, 0.0243], rpy: [-1.4993, 0.836, 0.38]}
  - {id: 4, link: lbr_iiwa_link_3, size_m: 0.08, xyz: [0.045, 0.1264, 0.1761], rpy: [1.142, 0.2973, 2.5715]}
  - {id: 5, link: lbr_iiwa_link_5, size_m: 0.08, xyz: [0.0122, -0.0749, 0.0539], rpy: [0.2666, 1.1583, -1.156]}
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
