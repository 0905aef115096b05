"""`python -m visarm_marker_tracker`: run the node."""

from .node import main

raise SystemExit(main())
