"""The one exception root of fleet (stdlib only, so every process may import it)."""

__all__ = [
    "CommandError",
    "ConfigError",
    "FleetError",
    "LearnerError",
    "ProtocolError",
    "QTableError",
    "RunError",
    "Stopped",
]


class FleetError(Exception):
    """Root of every error fleet raises on purpose; its message names the bad value."""


class ConfigError(FleetError):
    """A configuration value (CLI option, config file, queryable reply) is invalid."""


class CommandError(FleetError):
    """A runtime command (add/remove obstacle, resize) was refused; the message says why."""


class QTableError(FleetError):
    """A Q-table file is unreadable, corrupt, or does not fit the learner."""


class ProtocolError(FleetError):
    """A message on a fleet key does not match its schema; it is dropped and counted."""


class RunError(FleetError):
    """The run itself failed (a process crashed, no summary): exit code 1."""


class LearnerError(RunError):
    """A learner failed: a plug-in raised, or answered what no learner may (an action that is
    not one, a reward or state out of bounds). Its process stops with this one line."""


class Stopped(FleetError):
    """Asked to stop (SIGINT/SIGTERM) before there was anything to do: a clean exit, code 0."""
