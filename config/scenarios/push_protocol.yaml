# Push protocol (METHOD.md section 2, `visarm bench contact`): the iiwa holds a
# pose for 65 s and is pushed on the wrist at 20, 30, 40, 50 and 60 s (sideways
# and downwards: each push saturates a servo, q3 or q4, so the arm yields 1-7
# deg and returns; pushes the servos absorb do not move the arm at all and are
# invisible to any kinematic detector). 0.5-2.5 s is contact-free (camera
# calibration, thresholds).
# The benchmark runs it with seeds 1-5 (pixel noise, marker placement).
name: push_protocol
description: iiwa holding still, five pushes on link 7 at 20, 30, 40, 50, 60 s
robot: iiwa
duration_s: 65.0
seed: 1
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6], rate_hz: 30, pixel_noise_std: 2.0}
trajectory: {type: hold}
controller: {mode: open_loop}
environment:
  pushes:
    - {time_s: 20.0, link: lbr_iiwa_link_7, force_n: [0, 400, 0], duration_s: 0.2}
    - {time_s: 30.0, link: lbr_iiwa_link_7, force_n: [0, -400, 0], duration_s: 0.2}
    - {time_s: 40.0, link: lbr_iiwa_link_7, force_n: [0, 0, -350], duration_s: 0.2}
    - {time_s: 50.0, link: lbr_iiwa_link_7, force_n: [0, 400, 0], duration_s: 0.3}
    - {time_s: 60.0, link: lbr_iiwa_link_7, force_n: [0, -400, 0], duration_s: 0.3}
