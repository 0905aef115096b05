"""`python -m visarm_controller`: run the node."""

from .node import main

raise SystemExit(main())
