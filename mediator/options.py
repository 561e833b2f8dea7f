"""The mediator process's options (``fleet.options``): the same for ``python -m
fleet.mediator.node`` and ``fleet mediator``."""


from fleet.mediator.jams import HOLD, MIN_SIZE, RADIUS, STUCK_PX
from fleet.options import Option, connect_options, zenoh_config_option

OPTIONS = (
    connect_options()[0],
    Option("--run", required=True, help="The run's id."),
    zenoh_config_option(),
    connect_options()[1],
    Option("--radius", float, RADIUS, help="Agents closer than this (px) are in one group."),
    Option("--min-size", int, MIN_SIZE, help="A jam is a group of at least this many agents."),
    Option("--stuck-px", float, STUCK_PX, help="An agent that moved less than this between snapshots is stuck."),
    Option("--hold", int, HOLD, help="Ticks after a snapshot that its advice holds."),
)
