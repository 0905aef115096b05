description: speed on this machine - lockstep RTF (1 and 2 cameras), real-time rate and estimated fraction, latency, CPU per node, per-frame work against its floors
runner: realtime.run_realtime_bench
args: {scenario: default, cameras: [1, 2], duration_s: 10.0, realtime_wall_s: 30.0}
