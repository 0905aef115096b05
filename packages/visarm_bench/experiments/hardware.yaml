description: visarm on a real arm's interface - cold start from random poses (plates on the floor around the base; the default layout, and beside it the twin-plate and the cold-start layouts), the hardware node set against the ros2_control stand-in in real time, the watchdog, refused commands
runner: hardware.run_hardware_bench
args: {robot: iiwa, poses: 50, seed: 0, base_plates: 6, base_plate_size_m: 0.12, layouts: [config/markers/iiwa_twins.yaml, config/markers/iiwa_cold_start.yaml], within_s: 0.5, camera_hz: 30.0, measure_s: 30.0, lockstep_s: 10.0, live_runs: 3}
