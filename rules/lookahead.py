"""Next-state estimation (section 3.2, formulas 3 and 4): where a point a body sees will be after
an action.

A learner knows its own body: its speed (px per tick) and its turn step (degrees), its
``Motion``. An action turns the body by ``turn_sign(action)`` turn steps (clockwise positive),
then moves it one step along its new heading, except Wait, which neither turns nor moves. A
point seen at bearing b and distance d is, in the frame of the new heading V (x along it), at
d (cos, sin)(b - turn), and the body at (v, 0), so::

    D_{t+1} = O - (x, y)_{t+1}                          (3)
    d_{t+1} = sqrt(x_D^2 + y_D^2),  a_{t+1} = angle of D_{t+1} from V, clockwise   (4)

Two forms of the rule, the same operations in the same order, so the same bits (portable
arithmetic only: ``fleet.wire.arith``): ``relative`` for one point (the lean agent process),
``relative_array`` over numpy arrays (the batch learners). tests/rules/test_forms.py compares
them.
"""

from __future__ import annotations

import math
from collections import namedtuple

from fleet.wire.actions import ACTIONS, WAIT, turn_sign
from fleet.wire.arith import ArrayMath, atan2_deg, cos_sin_deg

__all__ = ["TURN_SIGN", "Motion", "move_of", "moves", "relative", "relative_array"]

# (a namedtuple, not a dataclass: importing dataclasses, and inspect, costs the onboard process
# memory: docs/performance.md)
#: What a learner knows about its own body: speed (px per tick) and turn step (degrees).
Motion = namedtuple("Motion", ["speed", "turn_deg"], defaults=[1.0, 10.0])


#: Each action's turn in turn steps, indexed by its code (``turn_sign``'s): left -1, right +1.
TURN_SIGN = tuple(turn_sign(a) for a in ACTIONS)


def move_of(action: int, motion: Motion) -> tuple[float, float]:
    """The body's move for an action: (its turn in degrees, clockwise; the step it then takes
    along its new heading, 0 for Wait)."""
    return TURN_SIGN[action] * motion.turn_deg, (0.0 if action == WAIT else motion.speed)


def moves(motion: Motion) -> tuple[tuple[float, float], ...]:
    """``move_of`` of every action code, indexed by it."""
    return tuple(move_of(a, motion) for a in ACTIONS)


# --------------------------------------------------------------------------- one point
def relative(b_deg: float, d: float, turn: float, v: float) -> tuple[float, float]:
    """(bearing, distance) of a point seen at (``b_deg``, ``d``) after turning by ``turn``
    degrees and stepping ``v`` px along the new heading: formulas (3) and (4)."""
    c, s = cos_sin_deg(b_deg - turn)
    # D_{t+1} = O - (x, y)_{t+1}  (3)
    ox = d * c - v
    oy = d * s
    # d_{t+1} = sqrt(x_D^2 + y_D^2)  (4)
    d1 = math.sqrt(ox * ox + oy * oy)
    if ox == 0.0 and oy == 0.0:
        # on the point itself: bearing 0
        return 0.0, d1
    # a_{t+1}: the angle from the new V, clockwise
    a1 = atan2_deg(oy, ox)
    if a1 < 0.0:
        a1 += 360.0
    if a1 >= 360.0:
        a1 = 0.0
    return a1, d1


# --------------------------------------------------------------------------- arrays
_ARRAY_MATH: list = []


def relative_array(b, d, turn, v):
    """``relative`` of each point (``b``, ``d``) after its own move (``turn``, ``v``: arrays of
    one per point, or scalars), to the bit."""
    if not _ARRAY_MATH:
        import numpy  # lazy: the lean agent process imports this module without numpy

        _ARRAY_MATH.append(ArrayMath(numpy))
    math_ = _ARRAY_MATH[0]
    c, sn = math_.cos_sin_deg(b - turn)
    ox = d * c - v
    oy = d * sn
    dd = math_.np.sqrt(ox * ox + oy * oy)
    ang = math_.atan2_deg(oy, ox)
    ang[ang < 0.0] += 360.0
    ang[ang >= 360.0] = 0.0
    # on the point itself: bearing 0
    ang[(ox == 0.0) & (oy == 0.0)] = 0.0
    return ang, dd
