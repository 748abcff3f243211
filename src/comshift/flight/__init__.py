"""Flight-side nodes: the real-time controller, the supervisor and the plate servo."""
