"""`python -m visarm_recorder`: run the node."""

from .node import main

raise SystemExit(main())
