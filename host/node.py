"""A learner host: many agents' learners in one process (a gateway computer), one Zenoh client.

The process is the one learner process (``fleet.agent.node.LearnerNode``), carrying a range of
agent ids on the host keys; this module adds what a gateway may afford and an onboard computer
may not: from ``BATCH_MIN`` learners on (or with ``--batch on``) it steps them together with
numpy (``host/batch.py``), bit for bit the same learners, so a run gives the same ``digest``
either way (docs/protocol.md, "Learner hosts").
"""

from __future__ import annotations

from fleet.agent import node
from fleet.host.batch import BATCH_MODES, stepper_of
from fleet.wire.errors import ConfigError

__all__ = [
    "main",
    "stepper_for",
]


def stepper_for(batch: str):
    """The stepper factory ``LearnerNode`` takes for a learner host under ``--batch batch``."""
    if batch not in BATCH_MODES:
        raise ConfigError(f"--batch must be auto, on or off, got {batch!r}")

    def make(config, learners: dict, world: dict):
        return stepper_of(learners, config, float(world["sensor_range"]), batch)

    return make


def main(argv: list[str] | None = None) -> int:
    """`python -m fleet.host.node --run R --ids 0-249 [--batch auto|on|off] ...`: the learner
    process (its options are agent/options.py), with numpy's stepper where it helps."""

    return node.main(argv, stepper_for=stepper_for)


if __name__ == "__main__":
    raise SystemExit(main())
