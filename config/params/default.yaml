# Node parameters (ROS 2 params-file format). The bringup adds per run:
# scenario (path of the resolved scenario), use_sim_time, lockstep and the
# recorder's output path.
/sim_hardware:
  ros__parameters:
    physics_rate_hz: 1000.0   # [Hz] PyBullet fixed step
    tick_rate_hz: 100.0       # [Hz] control tick: /clock, ground truth, lockstep
    watchdog_timeout_s: 0.2   # [s] hold position when commands stop this long
    servo_gain: 15.0          # [1/s] position servo gain
    accel_limit: 12.0         # [rad/s^2] servo acceleration limit
    real_time_factor: 1.0     # pace when not in lockstep (visarm up)
/camera_sim:
  ros__parameters:
    # auto = EGL when the plugin loads, else TinyRenderer. EGL (Mesa llvmpipe, 2 cores):
    # 18 ms/frame vs 14 ms for TinyRenderer, and its marker edges fit to 0.03 px
    # corners vs 0.37 px (TinyRenderer's rasteriser), 7x lower joint errors
    renderer: auto            # auto | egl | tiny
/recorder:
  ros__parameters:
    compression: zstd
/marker_tracker:
  ros__parameters:
    annotate_every: 1         # annotated image every N frames (only while subscribed); 0 = off
    corner_refinement: edges  # edges (line fits to the square's edges) | subpix (OpenCV's corners only)
    corner_offset_px: 0.0     # [px] outward corner correction (0.2 suits subpix: its corners sit inward)
    roi: true                 # detect in the box the estimate's plates span (whole image: without one, every 30th)
/state_estimator:
  ros__parameters:
    method: reprojection      # reprojection | full | chained
    calibration_frames: 10    # home views averaged for the camera extrinsic
    extrinsics_file: ""       # save/load cT_0 here to reuse it across runs
    iterations: 6             # Gauss-Newton iterations per frame
    huber_px: 2.0
    pixel_std: 0.5            # [px] corner noise fresh in every frame (filter weight, uncertainty)
    placement_in_update: true # each plate's placement error a shared bias of its corners in the
                              # update (consider states; off: the placements trusted)
    accel_std: 3.0            # [rad/s^2] constant-velocity model acceleration noise (0.5 lagged
                              # and overshot 2-4 mm on every stop: explored planes 1.9 -> 0.3 deg)
    view_weighting: true      # weight corners by the cosine of the marker viewing angle
    refine_frames: 30         # bundle-adjust the extrinsics over home views + 30 moving frames (0 = off)
    refine_spaced_frames: 30  # ... then this many more, poses apart, and a refinement over all (0 = none)
    refine_spacing_deg: 4.0   # [deg] ... each moved this far on some joint from the one before
    marker_std_mm: 5.0        # [mm] ... and the marker placements, with this prior (0 = trust the marker model)
    marker_std_deg: 3.0       # [deg] placement rotation prior (0 = off)
    model_offset_std_deg: 0.0 # [deg] > 0: also calibrate the arm model, joint zero offset prior (2 suits
                              # zeros set by hand; 0 = trust the URDF: the default, see README)
    model_length_std_mm: 5.0  # [mm] link (joint origin) length prior
    estimate_base: auto       # auto (scenario declares base motion, 2+ cameras) | always | never
    base_accel_std: 2.0       # [m/s^2] base acceleration noise (a shaking platform)
/contact_detector:
  ros__parameters:
    K: 10.0                   # [1/s] residual gain (bandwidth)
    calibration_s: 1.0        # [s] contact-free window for the thresholds ...
    calibration_delay_s: 1.0  # [s] ... starting this long after the home hold
    k_contact: 6.0            # thresholds: mean + k x spread of |r| per joint (contact / collision stop)
    k_stop: 12.0
    motion_margin: 0.25       # thresholds rise by this x the expected joint speed
    sheer_floor_deg: 0.2      # [deg] least sheer-difference threshold (was 0.5: push latency 140 -> 70-100 ms)
    reacquire_s: 0.3          # [s] no new contact this long after a joint comes into / goes out of view
    reacquire_joints: moved   # ... on it and the joints the change stepped over their threshold (moved), it alone (changed), it and the joints distal of it (distal), every joint (all)
    max_gap_s: 0.2            # [s] estimates resuming after a longer gap restart the residual (dropouts)
    gap_intervals: 3.0        # ... and than this many typical estimate intervals (slow cameras)
    confirm: 2                # successive estimates a contact's test must hold (one-frame estimation spikes)
    opposed: true             # residual and sheer difference of opposite signs (a contact; not a snap-back)
    jump_speed: 0.0           # > 0: an estimate faster than this x the velocity limit is an estimation jump
                              # (off: pushes that throw the arm 25-100 deg move it that fast, and were missed)
    lost_motion: 0.6          # a moving joint that lost this share of its speed, alone, is in contact
    lost_min_speed: 0.1       # [rad/s] ... when expected to move at least this fast
    dominance: 2.0            # a contact's joint: its sheer difference this x every other's (not a coupled error)
    thresholds_file: ""       # the cell's motion thresholds (visarm contact calibrate); "" = motion_margin
/constraint_explorer:
  ros__parameters:
    start_delay_s: 0.3        # [s] hold before the first exploratory move
