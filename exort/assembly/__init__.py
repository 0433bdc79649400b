"""The composition root: builds a run (driver, safety, controller, loop) from configuration.

``build`` assembles a therapy session's run, the driver through its registered factory
(``hal.registry``); ``safety_config`` reads the safety config and builds the supervisor;
``deploy_config`` reads a CAN deploy config file for the commands that need one outside a run.
"""
