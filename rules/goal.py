"""A cart's goal in its learner's rules (ours, not the paper's: docs/paper.md 27): the goal's
sector in the state, where the goal will be after an action, and the shaping reward toward it.

A cart is told where its next waypoint is in its own frame (bearing clockwise from its
heading, in degrees, and distance in px), as it is told where the obstacles are; it never sees
the map. A goal-directed learner's state is the approach's state times the goal's sector
(``sectors`` of 360/sectors degrees, the first centred on the heading, then clockwise); its
look-ahead moves the goal as it moves the obstacles (formulas 3 and 4: ``goal_after``); its
reward adds potential-based shaping, gamma Phi(s') - Phi(s) with Phi = -distance / sensor
range, which leaves the optimal policy as it is (Ng, Harada and Russell 1999).

Two forms of each rule, the same operations in the same order, so the same bits
(tests/rules/test_forms.py): one cart in pure Python (``goal_sector``, ``goal_after``,
``shaping``: the lean agent process), many over numpy (``sectors_array``, ``goals_after_array``,
``shaping_array``: the batch learners).
"""

from __future__ import annotations

from fleet.rules.lookahead import Motion, move_of, relative, relative_array
from fleet.wire.actions import WAIT

# the goal's sectors: 8 of 45 degrees; the contract's figure, which the Q-table's size follows
from fleet.wire.learner_config import GOAL_SECTORS

__all__ = [
    "GOAL_SECTORS",
    "goal_after",
    "goal_sector",
    "goals_after_array",
    "potential",
    "sectors_array",
    "shaping",
    "shaping_array",
]


# --------------------------------------------------------------------------- one cart
def goal_sector(bearing: float, sectors: int = GOAL_SECTORS) -> int:
    """The sector (0..sectors-1) of a goal at ``bearing`` degrees clockwise from the heading:
    sector 0 is centred on the heading, sector 1 the next clockwise, ..."""
    width = 360.0 / sectors
    k = int(((bearing + width / 2) % 360.0) / width)
    # (a bearing a hair under 360 - width/2 may round up to 360)
    return k if k < sectors else 0


def goal_after(bearing: float, distance: float, action: int, motion: Motion) -> tuple[float, float]:
    """Where the goal will be (bearing, distance) after ``action``: formulas (3) and (4) on the
    goal point, as the look-ahead does on the nearest obstacle (Wait: where it is)."""
    if action == WAIT:
        return bearing, distance
    turn, v = move_of(action, motion)
    return relative(bearing, distance, turn, v)


def potential(distance: float, sensor_range: float) -> float:
    """The shaping potential of a goal ``distance`` px away: Phi = -distance / sensor range."""
    return -distance / sensor_range


def shaping(d_now: float, d_next: float, gamma: float, sensor_range: float) -> float:
    """Potential-based shaping: gamma Phi(s') - Phi(s)."""
    return gamma * potential(d_next, sensor_range) - potential(d_now, sensor_range)


# --------------------------------------------------------------------------- arrays
def sectors_array(bearing, sectors: int = GOAL_SECTORS):
    """``goal_sector`` of each bearing."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    width = 360.0 / sectors
    k = (((bearing + width / 2) % 360.0) / width).astype(np.int64)
    return np.where(k < sectors, k, 0)


def goals_after_array(gb, gd, actions, turn_of, v_of):
    """``goal_after`` of each goal (``gb``, ``gd``) after its action (``actions``; ``turn_of`` and
    ``v_of``: each action code's turn and step, as arrays): new arrays."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    gb1, gd1 = gb.copy(), gd.copy()
    moving = np.nonzero(actions != WAIT)[0]
    if len(moving):
        act = actions[moving]
        gb1[moving], gd1[moving] = relative_array(gb[moving], gd[moving], turn_of[act], v_of[act])
    return gb1, gd1


def shaping_array(d_now, d_next, gamma: float, sensor_range: float):
    """``shaping`` of each pair of distances."""
    return gamma * (-d_next / sensor_range) - (-d_now / sensor_range)
