"""Action codes of the paper's four actions (section 3.1): part of the wire contract."""

from __future__ import annotations

__all__ = [
    "ACTIONS",
    "ACTION_NAMES",
    "KEEP_GOING",
    "N_ACTIONS",
    "TURN_LEFT",
    "TURN_RIGHT",
    "WAIT",
    "turn_sign",
]

#: Action codes: the columns of every Q-table, and the order of Algorithm 1's random choice.
#: The order its greedy loop scans them (which decides ties) is the learner's
#: (``fleet.wire.learner_config.GREEDY_ORDER``).
KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT = 0, 1, 2, 3
ACTIONS = (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT)
ACTION_NAMES = ("KeepGoing", "TurnLeft", "TurnRight", "Wait")
N_ACTIONS = len(ACTIONS)


def turn_sign(action: int) -> int:
    """-1 for a left turn, +1 for a right turn, 0 otherwise (angles grow clockwise)."""
    if action == TURN_LEFT:
        return -1
    if action == TURN_RIGHT:
        return 1
    return 0
