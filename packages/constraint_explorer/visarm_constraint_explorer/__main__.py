"""`python -m visarm_constraint_explorer`: run the node."""

from .node import main

raise SystemExit(main())
