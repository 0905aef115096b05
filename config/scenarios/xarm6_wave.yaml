# The UFACTORY xArm6 from its robot file alone (config/robots/xarm6.yaml: package:// mesh URIs,
# the advisor's 24-plate shell layout), kinematic control of a sinusoid on the estimates.
# The flange roll q6 is seen through the layout's plates facing along the flange axis (the
# earlier collar-only layout showed this camera none: q6 4.3 deg RMSE); measured (8 s, this
# camera): estimation RMSE q1-q5 0.35-0.85 deg, q6 1.9 deg.
name: xarm6_wave
description: xarm6, kinematic joint control on the estimates, one camera
robot: xarm6
duration_s: 8.0
seed: 3
cameras:
  - {name: cam0, position: [1.2, 1.0, 0.9], look_at: [0.25, 0.0, 0.3],
     width: 640, height: 480, fov_deg: 60, rate_hz: 30, pixel_noise_std: 2.0}
trajectory:
  type: sinusoid
  amplitude_deg: [15, 10, 10, 15, 15, 20]
  period_s: [8, 6, 7, 5, 6, 5]
controller: {mode: kinematic, space: joint, kp: 4.0}
