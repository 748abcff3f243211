"""Flying comshift: the real-time node's parts (supervisor, transport, plate node)."""
