"""`python -m visarm_sim_hardware`: run the node."""

from .node import main

raise SystemExit(main())
