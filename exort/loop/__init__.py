"""The control loop and its timing: the one ``ControlLoop``, the scheduler, the stop laws, resuming."""
