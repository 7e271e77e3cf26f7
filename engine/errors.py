"""The engine's error for a run that cannot start or continue (bad options, device, shard plan); the
CLI turns it into one line and exit status 2. Scenario, unit and store errors live with their
modules."""


class RunError(Exception):
    """A run that cannot start or continue: bad options, device, or store."""
