"""The mediator process's options (``fleet.options``): the same for ``python -m
fleet.mediator.node`` and ``fleet mediator``."""

import math

from fleet.mediator.jams import HOLD, MIN_SIZE, RADIUS, STUCK_PX
from fleet.options import Option, connect_options, zenoh_config_option
from fleet.wire.errors import ConfigError
from fleet.wire.messages import MAX_ADVICE_HOLD

__all__ = [
    "OPTIONS",
    "check",
]

OPTIONS = (
    connect_options()[0],
    Option("--run", required=True, help="The run's id."),
    zenoh_config_option(),
    connect_options()[1],
    Option("--radius", float, RADIUS, help="Agents closer than this (px) are in one group."),
    Option("--min-size", int, MIN_SIZE, help="A jam is a group of at least this many agents."),
    Option(
        "--stuck-px", float, STUCK_PX, help="An agent that moved less than this between snapshots is stuck."
    ),
    Option("--hold", int, HOLD, help="Ticks after a snapshot that its advice holds."),
    Option(
        "--steer",
        bool,
        help="Steer every agent of a jam toward free space (a heading straight out of it) "
        "instead of making all but one wait.",
    ),
    Option(
        "--advise",
        bool,
        True,
        negative="--no-advise",
        help="Advise jams (--no-advise: only assign bags, for a fleet run with --allocation mediator alone).",
    ),
)


def check(radius: float, min_size: int, stuck_px: float, hold: int) -> None:
    """ConfigError (one line) for a mediator setting that cannot work: a radius or stuck
    distance that is not a finite number (NaN included), a group of fewer than 2, or advice
    held for no tick or longer than the agents take (MAX_ADVICE_HOLD)."""

    if not (math.isfinite(radius) and radius > 0):
        raise ConfigError(f"--radius must be a positive number of px, got {radius!r}")
    if not (math.isfinite(stuck_px) and stuck_px >= 0):
        raise ConfigError(f"--stuck-px must be a number of px, 0 or more, got {stuck_px!r}")
    if min_size < 2:
        raise ConfigError(f"--min-size must be at least 2, got {min_size}")
    if not 1 <= hold <= MAX_ADVICE_HOLD:
        raise ConfigError(
            f"--hold must be in 1-{MAX_ADVICE_HOLD} ticks (longer advice is refused by the agents), "
            f"got {hold}"
        )
