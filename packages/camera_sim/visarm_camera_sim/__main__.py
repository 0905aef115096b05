"""`python -m visarm_camera_sim`: run the node."""

from .node import main

raise SystemExit(main())
