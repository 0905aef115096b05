# Closed loop on camera estimates (joint space), with a 0.5 s image dropout:
# the estimator stops publishing, the controller holds the last good
# estimate, and both resume by themselves when images return.
name: kinematic_dropout
description: iiwa joint-space kinematic control on estimates, camera dropout 3.0-3.5 s
robot: iiwa
duration_s: 6.0
seed: 7
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6], rate_hz: 30, pixel_noise_std: 2.0,
     dropouts: [{from_s: 3.0, to_s: 3.5}]}
trajectory:
  type: sinusoid
  amplitude_deg: [15, 8, 0, 10, 0, 0, 0]
  period_s: [6, 5, 6, 4, 6, 6, 6]
controller: {mode: kinematic, space: joint, kp: 4.0, stale_timeout_s: 0.1}
