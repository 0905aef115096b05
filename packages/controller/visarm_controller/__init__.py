"""controller node: turns the scenario's reference into joint commands (see node.py)."""
