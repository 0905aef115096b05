description: the live view - estimate-to-viewer latency through the Foxglove bridge in real time, and the graph's CPU without the bridge, with it, and with a viewer on the shipped layout's channels
runner: live_view.run_live_view_bench
args: {scenario: default, duration_s: 10.0, realtime_wall_s: 30.0, repeats: 3}
