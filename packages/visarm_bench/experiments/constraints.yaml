description: constraint estimation from exploration (2-D table, noise sweep, planes, joint brakes)
runner: constraints.run_constraints_bench
