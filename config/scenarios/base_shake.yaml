# Mobile platform under a hydraulic tool: the base shakes 5 mm at 2 Hz while
# q1 waves; two cameras (side and high).
name: base_shake
description: iiwa on a shaking base, two cameras
robot: iiwa
duration_s: 6.0
seed: 6
cameras:
  - {name: side,  position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6], rate_hz: 30, pixel_noise_std: 1.0}
  - {name: high,  position: [0.0, 1.5, 1.4], look_at: [0.25, 0.0, 0.6], rate_hz: 15, pixel_noise_std: 1.0,
     dropouts: [{from_s: 2.0, to_s: 2.5}]}
trajectory:
  type: sinusoid
  amplitude_deg: [15, 0, 0, 0, 0, 0, 0]
  period_s: 6.0
controller: {mode: open_loop}
environment:
  base_motion: {amplitude_m: [0.005, 0.005, 0.0], frequency_hz: 2.0}
