"""Offline research: lockstep simulation, the paper's comparison, sweeps, tuning, scenarios, metrics, figures."""
