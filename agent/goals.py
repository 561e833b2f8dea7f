"""Goals for carts that carry bags (issue 31, items 3 and 4): the goal's sector, the shaping
reward, and the reactive controller that is the learners' baseline.

A cart is told where its next waypoint is, in its own frame (bearing clockwise from its
heading, in degrees, and distance in px), as it is told where the obstacles are; it never sees
the map. Pure Python, portable arithmetic only: this runs on the onboard computer.
"""

from __future__ import annotations

from fleet.agent.encoders import Motion, _relative, _step
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT

# the goal's sectors: 8 of 45 degrees, the first centred on the heading (clockwise); the contract's
# figure, which the Q-table's size follows
from fleet.wire.learner_config import GOAL_SECTORS


def goal_sector(bearing: float, sectors: int = GOAL_SECTORS) -> int:
    """The sector (0..sectors-1) of a goal at ``bearing`` degrees clockwise from the heading:
    sector 0 is centred on the heading, sector 1 the next clockwise, ..."""
    width = 360.0 / sectors
    k = int(((bearing + width / 2) % 360.0) / width)
    return k if k < sectors else 0  # (a bearing a hair under 360 - width/2 may round up to 360)


def potential(distance: float, sensor_range: float) -> float:
    """The shaping potential of a goal ``distance`` px away: Phi = -distance / sensor range."""
    return -distance / sensor_range


def shaping(d_now: float, d_next: float, gamma: float, sensor_range: float) -> float:
    """Potential-based shaping (Ng, Harada and Russell 1999): gamma Phi(s') - Phi(s), which
    leaves the optimal policy as it is."""
    return gamma * potential(d_next, sensor_range) - potential(d_now, sensor_range)


def goal_after(bearing: float, distance: float, action: int, motion: Motion) -> tuple[float, float]:
    """Where the goal will be (bearing, distance) after ``action``: formulas (3) and (4) on the
    goal point, as the look-ahead does on the nearest obstacle (Wait: where it is)."""
    if action == WAIT:
        return bearing, distance
    turn, v = _step(action, motion)
    return _relative(bearing, distance, turn, v)


class ReactiveController:
    """The baseline with no learning: head for the goal, turn away from the nearest object
    ahead within ``avoid`` px, wait when one is within ``stop`` px ahead (Wait enabled).

    "Ahead" is within ``cone`` degrees either side of the heading. Facing the goal means within
    half a turn step of it; otherwise it turns towards the goal's side (the shorter way). Two
    rules keep it from being trapped by the pure rule's fixed points: after turning away from an
    object it keeps going for ``detour`` decisions before it steers for the goal again (else
    it would turn back into the same object), and it waits at most ``patience`` decisions in a
    row (a blocking obstacle never moves: then it turns away)."""

    name = "reactive"

    def __init__(
        self,
        motion: Motion,
        wait_enabled: bool = True,
        avoid: float = 30.0,
        stop: float = 12.0,
        cone: float = 45.0,
        detour: int = 15,
        patience: int = 3,
    ) -> None:
        self.motion, self.wait_enabled = motion, wait_enabled
        self.avoid, self.stop, self.cone = avoid, stop, cone
        self.detour, self.patience = detour, patience
        self.going = 0  # decisions of the detour left
        self.waited = 0  # Waits in a row

    def decide(self, bearings: list[float], distances: list[float], goal_bearing: float) -> int:
        near_b, near_d = 0.0, None
        for b, d in zip(bearings, distances):
            ahead = b <= self.cone or b >= 360.0 - self.cone
            if ahead and d < self.avoid and (near_d is None or d < near_d):
                near_b, near_d = b, d
        if near_d is not None:
            if near_d < self.stop and self.wait_enabled and self.waited < self.patience:
                self.waited += 1
                return WAIT
            self.waited, self.going = 0, self.detour
            return TURN_LEFT if near_b <= 180.0 else TURN_RIGHT  # (away from its side)
        self.waited = 0
        if self.going > 0:
            self.going -= 1
            return KEEP_GOING
        half = self.motion.turn_deg / 2
        if goal_bearing <= half or goal_bearing >= 360.0 - half:
            return KEEP_GOING
        return TURN_RIGHT if goal_bearing < 180.0 else TURN_LEFT
