# The scenario of the shipped sample bag (bags/sample.mcap): the default
# scenario, shortened to 5 s, with one noise-free camera (noise-free renders
# compress well, keeping the bag small) and one push on the wrist at 3.5 s
# (after the contact-free calibration window, 1.5-2.5 s), so replay exercises
# the contact detector too. Made with:
#   visarm run config/scenarios/sample.yaml --record bags/sample.mcap --metrics bags/sample_metrics.json
name: sample
description: short recording for the sample bag and the replay tests
robot: iiwa
# the layout the bag was recorded with (the iiwa's single-view layout of the time)
markers: ../markers/iiwa_single_view.yaml
duration_s: 5.0
seed: 1
cameras:
  - {name: cam0, position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6], rate_hz: 30, pixel_noise_std: 0.0}
trajectory:
  type: sinusoid
  amplitude_deg: [20, 10, 0, 15, 0, 0, 0]
  period_s: [8, 6, 8, 5, 8, 8, 8]
controller: {mode: open_loop}
environment:
  pushes:
    - {time_s: 3.5, link: lbr_iiwa_link_7, force_n: [0, 400, 0], duration_s: 0.2}
