description: contacts under any motion (issue 17) - the cell calibrated once, then 20 random contact-free motions (10 min), brakes on every joint during random motion, graded pushes on every link, the push protocol; ours vs the published detector on the same estimates
runner: contact_motion.run_contact_motion_bench
args:
  robot: iiwa
  calibration_s: 60.0
  calibration_seed: 1
  free_trials: 20
  free_s: 30.0
  brake_trials: 2
  seed: 9200
