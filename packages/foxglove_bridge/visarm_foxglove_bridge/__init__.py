"""foxglove_bridge node: the graph live in Foxglove over a WebSocket (see node.py)."""
