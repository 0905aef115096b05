"""recorder node: writes topics to an MCAP bag (see node.py)."""
