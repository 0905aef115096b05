description: the circle task cut by a table, with the online adaptation and without it (live graph)
runner: constraints.run_task_bench
