description: estimation from seeded random camera placements on a shell 1.4-2.5 m from the base, per robot and camera count
runner: estimation.run_placement_bench
args: {robots: [iiwa, panda], placements: 20, cameras: [1, 2], seed: 7000}
