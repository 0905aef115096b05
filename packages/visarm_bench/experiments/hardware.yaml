description: visarm on a real arm's interface - cold start from random poses (base plates), the hardware node set against the ros2_control stand-in in real time, the watchdog, refused commands
runner: hardware.run_hardware_bench
args: {robot: iiwa, poses: 50, seed: 0, base_plates: 4, within_s: 0.5, camera_hz: 30.0, measure_s: 30.0, lockstep_s: 10.0}
