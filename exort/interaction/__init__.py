"""Physical human-robot interaction: the interaction-torque estimate (``momentum_observer``)."""
