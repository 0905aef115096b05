# Default scenario: the iiwa waves joints 1, 2 and 4 in front of one camera.
name: default
description: iiwa, open-loop sinusoid on q1, q2, q4, one 640x480 camera at 30 Hz
robot: iiwa
duration_s: 10.0
seed: 1
home_deg: [0, 20, 0, -60, 0, 50, 0]
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6],
     width: 640, height: 480, fov_deg: 60, rate_hz: 30, pixel_noise_std: 2.0}
trajectory:
  type: sinusoid
  amplitude_deg: [20, 10, 0, 15, 0, 0, 0]
  period_s: [8, 6, 8, 5, 8, 8, 8]
controller: {mode: open_loop}
