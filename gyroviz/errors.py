"""The one exception family of gyroviz.

Every message names the bad value and what is allowed, so the CLI can print it as one line.
"""


class GyrovizError(Exception):
    """Base of every error gyroviz raises on purpose."""

    exit_code = 1


class ParameterError(GyrovizError, ValueError):
    """A parameter, option or input file that is not allowed."""

    exit_code = 2


class SimulationError(GyrovizError, RuntimeError):
    """The integration could not go on: escape over the barrier, step-size collapse."""


class RecordingError(GyrovizError, OSError):
    """An MCAP recording that cannot be written or read."""
