"""The mediator process's options (``fleet.options``): the same for ``python -m
fleet.mediator.node`` and ``fleet mediator``."""

from pathlib import Path

from fleet.mediator.jams import HOLD, MIN_SIZE, RADIUS, STUCK_PX
from fleet.options import Option

OPTIONS = (
    Option("--connect", repeat=True, help="The world's endpoint, e.g. tcp/HOST:7447 (repeatable)."),
    Option("--run", required=True, help="The run's id."),
    Option("--zenoh-config", Path, help="A full Zenoh configuration file."),
    Option("--connect-timeout", float, 10.0, help="Seconds to reach the world at start."),
    Option("--radius", float, RADIUS, help="Agents closer than this (px) are in one group."),
    Option("--min-size", int, MIN_SIZE, help="A jam is a group of at least this many agents."),
    Option("--stuck-px", float, STUCK_PX, help="An agent that moved less than this between snapshots is stuck."),
    Option("--hold", int, HOLD, help="Ticks after a snapshot that its advice holds."),
)
