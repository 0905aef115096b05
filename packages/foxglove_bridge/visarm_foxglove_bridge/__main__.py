"""`python -m visarm_foxglove_bridge`: run the node."""

try:
    from .node import main
except KeyboardInterrupt:  # Ctrl-C while the node's modules load: a quiet stop
    raise SystemExit(130) from None

raise SystemExit(main())
