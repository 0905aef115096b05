"""`python -m visarm_contact_detector`: run the node."""

from .node import main

raise SystemExit(main())
