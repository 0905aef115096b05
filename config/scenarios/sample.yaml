# The scenario of the shipped sample bag (bags/sample.mcap): 3 s of the iiwa
# waving q1, q2, q4, one noise-free camera (noise-free renders compress well,
# keeping the bag small). Made with:
#   visarm run config/scenarios/sample.yaml --record bags/sample.mcap --metrics bags/sample_metrics.json
name: sample
description: short recording for the sample bag and the replay tests
robot: iiwa
duration_s: 3.0
seed: 1
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6], rate_hz: 30, pixel_noise_std: 0.0}
trajectory:
  type: sinusoid
  amplitude_deg: [20, 10, 0, 15, 0, 0, 0]
  period_s: [4, 3, 4, 3, 4, 4, 4]
controller: {mode: open_loop}
