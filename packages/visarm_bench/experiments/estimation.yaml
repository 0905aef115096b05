description: estimation accuracy and latency, ours vs the published baselines (1 and 2 cameras, clean/noisy), closed loop, base motion
runner: estimation.run_estimation_bench
args: {closed: true}
