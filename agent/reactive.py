"""The baggage carts' baseline with no learning (issue 31, item 4): head for the goal, turn away
from the nearest object ahead, wait when blocked.

``ReactiveController`` is the rule; ``ReactiveLearner`` carries it behind the learner protocol
(fleet.agent.protocol), so that every runner drives it as it drives a learner. It reads the goal
reading (a scenario with stations) and never learns: its reward is 0, and its table, which the
protocol asks of every learner, stays empty (all zeros: the digest covers it as any).
Pure Python, portable arithmetic only: this runs on the onboard computer.
"""

from __future__ import annotations

import random

from fleet.agent.protocol import Decision, Learner
from fleet.agent.qtable import QTable
from fleet.rules.lookahead import Motion
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.learner_config import LearnerConfig, n_states_of

__all__ = ["ReactiveController", "ReactiveLearner"]


class ReactiveController:
    """The baseline with no learning: head for the goal, turn away from the nearest object
    ahead within ``avoid`` px, wait when one is within ``stop`` px ahead (Wait enabled).

    "Ahead" is within ``cone`` degrees either side of the heading. Facing the goal means within
    half a turn step of it; otherwise it turns towards the goal's side (the shorter way). Two
    rules keep it from being trapped by the pure rule's fixed points: after turning away from an
    object it keeps going for ``detour`` decisions before it steers for the goal again (else
    it would turn back into the same object), and it waits at most ``patience`` decisions in a
    row (a blocking obstacle never moves: then it turns away). Under ``contact = "block"`` its
    bumper (``bumped``): after a move the world cancelled, it turns away from the nearest
    object on any side (the thing it met) and keeps going the detour; a cart beside it blocks
    every move with a part towards it, which the cone ahead does not see."""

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
        # decisions of the detour left, and Waits in a row
        self.going = 0
        self.waited = 0
        # whether its last move was cancelled (contact block)
        self.bump = False

    def bumped(self) -> None:
        """Its last move was cancelled: the next decision turns away from what it met."""
        self.bump = True

    def decide(self, bearings: list[float], distances: list[float], goal_bearing: float) -> int:
        if self.bump:  # (the bumper: away from the nearest object, whichever side it is on)
            self.bump = False
            if distances:
                d = min(distances)
                b = bearings[distances.index(d)]
                self.waited, self.going = 0, self.detour
                return TURN_LEFT if b <= 180.0 else TURN_RIGHT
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
            # (away from its side)
            return TURN_LEFT if near_b <= 180.0 else TURN_RIGHT
        self.waited = 0
        if self.going > 0:
            self.going -= 1
            return KEEP_GOING
        half = self.motion.turn_deg / 2
        if goal_bearing <= half or goal_bearing >= 360.0 - half:
            return KEEP_GOING
        return TURN_RIGHT if goal_bearing < 180.0 else TURN_LEFT


class ReactiveLearner(Learner):
    """``ReactiveController`` behind the learner protocol: its action, a reward of 0, state 0."""

    name = "reactive"

    def __init__(
        self,
        config: LearnerConfig,
        motion: Motion,
        rng: random.Random,
        sensor_range: float = 100.0,
        qtable: QTable | None = None,
    ) -> None:
        super().__init__(config, motion, rng, sensor_range, qtable)
        if self.q is None:
            self.q = QTable(n_states_of(config.to_dict()))
        self.controller = ReactiveController(motion, config.wait_enabled)

    def bumped(self) -> None:
        """The controller's bumper (``ReactiveController.bumped``)."""
        self.controller.bumped()

    def step(self, bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) -> Decision:
        a = self.controller.decide(bearings, distances, float(goal[0]) if goal is not None else 0.0)
        self.steps += 1
        return Decision(a, 0.0, 0, 0)
