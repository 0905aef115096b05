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
    renderer: auto            # auto (EGL if it loads, else TinyRenderer) | egl | tiny
/recorder:
  ros__parameters:
    compression: zstd
