"""The world process's options (``fleet.options``): the same for ``python -m fleet.world.node``
and ``fleet world``. The run's own options (agents, size, approach, ...) come as a RunSpec:
``fleet world`` builds it from ``fleet run``'s options, the node reads it from ``--spec``."""

from pathlib import Path

from fleet.options import Option, zenoh_config_option
from fleet.wire.keys import parse_ids

__all__ = [
    "AGENT_TIMEOUT",
    "OPTIONS",
    "SPEC",
    "admission",
]

#: One definition for `fleet world` and `fleet run`.
AGENT_TIMEOUT = Option(
    "--agent-timeout",
    float,
    2.0,
    help="Lockstep: seconds to wait for a live agent that does not answer (then it is not "
    "waited on until it answers again); realtime: how long the first tick waits.",
)

OPTIONS = (
    Option(
        "--listen",
        default="tcp/127.0.0.1:7447",
        help="Where the world's Zenoh session listens; tcp/0.0.0.0:7447 to accept other hosts.",
    ),
    zenoh_config_option(),
    Option(
        "--join-timeout",
        float,
        60.0,
        help="Seconds to wait for the expected agents (and monitor) before starting with those alive.",
    ),
    AGENT_TIMEOUT,
    Option(
        "--resume",
        bool,
        help="Continue from the world's checkpoint in its run directory (world-state.msgpack), if any.",
    ),
    Option(
        "--wait-monitor",
        bool,
        help="The first tick also waits for a monitor (within --join-timeout), "
        "so that its figures cover every tick.",
    ),
    Option(
        "--record",
        bool,
        help="Record the run to <out>/run.mcap: the world starts a monitor of its own that "
        "records (and writes <out>'s series and summary), never slowing its ticks.",
    ),
    Option(
        "--admit-ids",
        default="",
        help="Agent ids admitted beyond 0..N-1 (N: --agents), e.g. 100-199,300; 'any' admits every id. "
        "A token of an agent not admitted is refused and counted.",
    ),
)


def admission(n_agents: int, admit_ids: str):
    """Which agent ids a world admits: 0..n_agents-1, and ``admit_ids`` ("" none, "any" all,
    or ids as ``parse_ids`` reads them); ConfigError on a bad list."""
    if admit_ids.strip() == "any":
        return lambda aid: True

    extra = frozenset(parse_ids(admit_ids)) if admit_ids.strip() else frozenset()
    return lambda aid: 0 <= aid < n_agents or aid in extra


#: The node's own: the run it serves.
SPEC = Option(
    "--spec", Path, required=True, help="The run's config.json (a RunSpec), as `fleet run` writes it."
)
