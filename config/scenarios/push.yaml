# Push protocol (METHOD.md section 2), shortened: the arm holds a pose and is
# pushed on the wrist twice (400 N saturates a servo: the arm yields ~2 deg
# and returns). 0.5-2.5 s is contact-free (camera calibration, contact
# thresholds).
name: push
description: iiwa holding still, two pushes on link 7
robot: iiwa
duration_s: 7.0
seed: 3
trajectory: {type: hold}
controller: {mode: open_loop}
environment:
  pushes:
    - {time_s: 3.0, link: lbr_iiwa_link_7, force_n: [0, 400, 0], duration_s: 0.2}
    - {time_s: 5.0, link: lbr_iiwa_link_7, force_n: [0, -400, 0], duration_s: 0.2}
