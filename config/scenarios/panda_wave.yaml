# The Franka Panda (config/robots/panda.yaml, the advisor's 30-plate layout) waves every joint
# under kinematic joint-space control on the estimates, one camera.
name: panda_wave
description: panda, kinematic control of a multi-joint sinusoid on the estimates, one camera
robot: panda
duration_s: 8.0
seed: 2
cameras:
  - {name: cam0, position: [1.3, 1.1, 1.0], look_at: [0.3, 0.0, 0.4],
     width: 640, height: 480, fov_deg: 60, rate_hz: 30, pixel_noise_std: 2.0}
trajectory:
  type: sinusoid
  amplitude_deg: [15, 10, 10, 15, 15, 15, 20]
  period_s: [8, 6, 7, 5, 6, 5, 4]
controller: {mode: kinematic, space: joint, kp: 4.0}
