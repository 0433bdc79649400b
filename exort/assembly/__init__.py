"""The composition root: builds a run (driver, safety, controller, loop) from configuration, and runs it.

``build`` assembles a therapy session's run, the driver through its registered factory
(``hal.registry``); ``session_runner`` runs it with its record, telemetry and operator inputs, and
``summary`` gives its end-of-run figures; ``safety_config`` reads the safety config and builds the
supervisor; ``deploy_config`` reads a CAN deploy config file for the commands that need one outside a run.
"""
