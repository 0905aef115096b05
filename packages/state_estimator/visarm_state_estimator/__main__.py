"""`python -m visarm_state_estimator`: run the node."""

from .node import main

raise SystemExit(main())
