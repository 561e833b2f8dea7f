"""The learner process's options (``fleet.options``): the same for ``python -m fleet.agent.node``,
``python -m fleet.host.node`` and ``fleet agent``."""

from pathlib import Path

from fleet.options import Option, connect_options, zenoh_config_option
from fleet.wire.errors import ConfigError
from fleet.wire.keys import parse_ids

__all__ = [
    "OPTIONS",
    "placement",
]

OPTIONS = (
    connect_options()[0],
    Option("--run", required=True, help="The run's id (printed by `fleet world`)."),
    Option("--id", int, help="This agent's id: one learner, one lean process (an onboard computer)."),
    Option("--ids", help="A learner host instead: the agent ids it carries, e.g. 0-249 or 0-9,20,30-39."),
    Option("--host-id", help="With --ids: the host's id (default h<lowest id>)."),
    Option(
        "--batch",
        default="auto",
        choices=("auto", "on", "off"),
        help="With --ids: step the learners with numpy: auto (from 32 learners, where supported), on, off.",
    ),
    Option(
        "--learner",
        help="This learner's algorithm, instead of the fleet's: sarsa, q-learning, expected-sarsa "
        "or module:Class (docs/learners.md).",
    ),
    Option("--checkpoint-dir", Path, Path("."), help="Where agent-<id>.qtable is kept."),
    Option(
        "--resume",
        bool,
        True,
        negative="--no-resume",
        help="Resume from the agent's checkpoint when there is one (--no-resume: start afresh).",
    ),
    Option(
        "--initial", Path, help="A directory of agent-<id>.qtable files to start from (when not resuming)."
    ),
    zenoh_config_option(),
    connect_options()[1],
    Option("--config-timeout", float, 30.0, help="Seconds to wait for the world's configuration."),
)


def placement(a, numpy: bool) -> tuple[list[int], str | None]:
    """(the agent ids, the learner host's id or None) of parsed options ``a``; ConfigError for
    options that do not make a learner process (``numpy``: whether this process may step a
    host's learners with numpy, as ``fleet.host.node`` may and the lean one may not)."""
    if (a.id is None) == (a.ids is None):
        raise ConfigError("give either --id N (one learner) or --ids RANGE (a learner host)")
    if a.id is not None and a.id < 0:
        raise ConfigError(f"agent id must be non-negative, got {a.id}")
    if not numpy and a.batch == "on":
        raise ConfigError("--batch on needs numpy: run python -m fleet.host.node (fleet agent --ids does)")
    if not a.connect and a.zenoh_config is None:
        raise ConfigError("give --connect ENDPOINT (or --zenoh-config FILE)")
    ids = [a.id] if a.ids is None else parse_ids(a.ids)
    return ids, (None if a.ids is None else (a.host_id or f"h{ids[0]}"))
