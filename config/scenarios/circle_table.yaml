# Task adaptation (METHOD.md sections 2-3, online): the iiwa's wiping tip
# traces a vertical circle (x-z plane) whose lower part dips 3.5 cm into a
# table. The first time it hits the table the contact detector fires, the
# constraint explorer explores Cartesian directions (the 12 most spread of a
# 6 x 6 sphere of 5 cm moves: its 10 s budget) on the camera estimates,
# publishes the table's constraint and hands back (at about 15 s): the controller then stops every command step on the estimated
# surface and slides along it — the circle gets a flat side — and commands
# leaving the table are free.
name: circle_table
description: iiwa_wiper circle cut by a table; contact -> exploration -> circle with a flat side
robot: iiwa_wiper
duration_s: 26.0                  # the hand-back, the resume, then one whole circle
seed: 5
home_deg: [0, 20, 0, -60, 0, 50, 0]
home_hold_s: 1.0
trajectory:                      # starts at the top (the home tip), first contact at ~3.8 s: after the
  type: circle                   # contact detector's contact-free calibration window (2-3 s)
  center: [0.6463, 0.0, 0.6529]
  radius_m: 0.08
  normal: [0, 1, 0]
  period_s: 8.0
  approach_s: 0.0
controller: {mode: open_loop}
exploration: {on_contact: true, space: cartesian, cartesian_grid: 6, cartesian_amplitude_m: 0.05, repeat_after_s: 60, max_s: 10,
              move_s: 0.2, settle_s: 0.2, rest_s: 0.2}
environment:
  surfaces: [{point: [0.6463, 0.0, 0.5929], normal: [0, 0, 1], size_m: 0.3, friction: 0.2}]   # tip z >= 0.6079
