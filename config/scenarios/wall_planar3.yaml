# Planar 3-DOF arm (links 1 m, 1 kg) whose end effector is driven into a
# rigid wall y = 2.5 m (normal -y) and along it: the wall really stops it.
name: wall_planar3
description: planar3 slides along a wall (METHOD.md section 4 set-up)
robot: planar3
duration_s: 4.0
seed: 4
home_deg: [30, 60, 30]
cameras:
  - {name: cam0, position: [1.0, 0.8, 4.0], look_at: [1.0, 0.8, 0.0], up: [0, 1, 0],
     width: 640, height: 480, fov_deg: 60, rate_hz: 30}
trajectory:
  type: waypoints
  times_s: [0.5, 2.0, 3.5]
  joints_deg: [[30, 60, 30], [45, 40, 30], [20, 50, 40]]
controller: {mode: open_loop}
environment:
  surfaces: [{point: [0.0, 2.5, 0.1], normal: [0, -1, 0], size_m: 4.0}]
