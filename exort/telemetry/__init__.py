"""Telemetry: the preallocated sample ring (``ring``) and its consumers (record, Rerun, flight recorder)."""
