description: the Panda from two random cameras (10 seeded pairs) — a benchmark added as data
runner: estimation.run_placement_bench
args: {robots: [panda], placements: 10, cameras: [2], seed: 7000}
