# Push protocol (METHOD.md section 2, `visarm bench contact`): the iiwa holds a
# pose for 65 s and is pushed on the wrist at 20, 30, 40, 50 and 60 s from five
# directions (400 N for 0.2 s saturates a servo: the arm yields a few degrees
# and returns). 0.5-2.5 s is contact-free (camera calibration, thresholds).
# The benchmark runs it with seeds 1-5 (pixel noise, marker placement).
name: push_protocol
description: iiwa holding still, five pushes on link 7 at 20, 30, 40, 50, 60 s
robot: iiwa
duration_s: 65.0
seed: 1
trajectory: {type: hold}
controller: {mode: open_loop}
environment:
  pushes:
    - {time_s: 20.0, link: lbr_iiwa_link_7, force_n: [0, 400, 0], duration_s: 0.2}
    - {time_s: 30.0, link: lbr_iiwa_link_7, force_n: [0, -400, 0], duration_s: 0.2}
    - {time_s: 40.0, link: lbr_iiwa_link_7, force_n: [400, 0, 0], duration_s: 0.2}
    - {time_s: 50.0, link: lbr_iiwa_link_7, force_n: [-400, 0, 0], duration_s: 0.2}
    - {time_s: 60.0, link: lbr_iiwa_link_7, force_n: [0, 280, 280], duration_s: 0.2}
