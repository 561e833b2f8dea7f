"""The fleet's contract: action codes, key expressions and message schemas (stdlib + msgpack).

Every process imports this module and nothing else to talk to another process; see
docs/protocol.md for the table of keys. It must stay free of numpy and zenoh so that the
lean agent process can import it.
"""

from __future__ import annotations

#: Action codes, in the order Algorithm 1 iterates them. KeepGoing comes first so that a
#: tie between Q-values keeps KeepGoing (Algorithm 1 starts from A <- keepGoing and only
#: replaces it on a strictly greater value).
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
