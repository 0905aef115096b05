"""contact_detector node: contacts from camera estimates alone (see node.py)."""
