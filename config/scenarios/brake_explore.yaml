# Online constraint exploration (METHOD.md section 3, `constraint_explorer`):
# q1 is driven at 20 deg/s (from 3 s, after the contact-free calibration window
# 1.5-2.5 s) into a unilateral software brake at -1 deg (it blocks within
# 50 ms of the motion start); the
# contact detector fires, the constraint explorer takes over the commands,
# explores the joint the contact implicates (+- q1, 5 deg, about 3 s) on the
# camera estimates, publishes the constraint and hands back: the task
# resumes with the brake's direction projected out (q1 no longer pushed into
# the brake) for the rest of the run.
name: brake_explore
description: iiwa, q1 into a brake, joint-space exploration, task resumed under the constraint
robot: iiwa
duration_s: 12.0
seed: 2
home_deg: [0, 20, 0, -60, 0, 50, 0]
trajectory:
  type: waypoints
  times_s: [2.5, 3.5]
  joints_deg: [[0, 20, 0, -60, 0, 50, 0], [-20, 20, 0, -60, 0, 50, 0]]
controller: {mode: open_loop}
exploration: {on_contact: true, space: joint, joint_mixed_moves: 4, move_s: 0.3, settle_s: 0.4, rest_s: 0.3}
environment:
  brakes:
    - {joint: 1, angle_deg: -1, kind: unilateral, from_s: 0.0}
