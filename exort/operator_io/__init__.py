"""Operator I/O around a running session: the control socket, the keys, fault drills."""
