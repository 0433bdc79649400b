"""The composition root: builds a run (backend, safety, controller, loop) from configuration."""
