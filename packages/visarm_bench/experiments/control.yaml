description: torque control, wall slide and wiping (projected dynamics, optimal control, baselines)
runner: control.run_control_bench
