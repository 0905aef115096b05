# The scenario-format example: q1 waves +-20 deg, one camera, the default
# markers given explicitly, a camera dropout from 5 to 6 s.
name: wave_q1
description: iiwa waves q1 in front of one camera (with a 1 s image dropout)
robot: iiwa
duration_s: 20.0
seed: 1
home_deg: [0, 20, 0, -60, 0, 50, 0]
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6],
     width: 640, height: 480, fov_deg: 60, rate_hz: 30,
     pixel_noise_std: 2.0, dropouts: [{from_s: 5.0, to_s: 6.0}]}
markers:
  - {id: 0, link: lbr_iiwa_link_2, size_m: 0.08, xyz: [-0.0386, 0.1144, 0.1245], rpy: [-0.3715, -0.5918, -0.3491]}
  - {id: 1, link: lbr_iiwa_link_4, size_m: 0.08, xyz: [-0.0141, 0.1287, -0.0793], rpy: [2.9506, 0.4758, -1.7453]}
  - {id: 2, link: lbr_iiwa_link_6, size_m: 0.08, xyz: [0.0308, 0.0113, 0.0911], rpy: [-0.1743, -0.2988, -2.2689]}
  - {id: 3, link: lbr_iiwa_link_7, size_m: 0.08, xyz: [-0.0255, 0.0753, 0.0938], rpy: [-1.4993, 0.836, 0.38]}
  # (the published 4-marker layout; the default layout adds links 3 and 5)
trajectory:
  type: sinusoid
  amplitude_deg: [20, 0, 0, 0, 0, 0, 0]
  period_s: [8, 8, 8, 8, 8, 8, 8]
controller: {mode: open_loop}
