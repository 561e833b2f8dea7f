"""An experiment, not a built-in (issue 48, item 2, in progress): a goal learner whose actions are
relative to the cart's waypoint, as a plug-in of the learner interface (docs/learners.md).

    PYTHONPATH=examples fleet run --scenario lane --goal --delivery-reward 10 \\
        --learner waypoint_learner:WaypointLearner --clock lockstep --transport inproc

It keeps the paper's learner (tabular SARSA, Algorithm 4, the approach's obstacle state and
its look-ahead reward) and changes what the issue names:

- **actions** relative to the waypoint: steer to it, veer ``VEER`` degrees left or right of it,
  wait; each becomes one of the paper's four for the world (turn toward the aimed bearing, or
  keep going within half a turn step of it);
- **state**: the approach's obstacle state x the waypoint's sector (8) x near/far (``NEAR`` px);
- **reward**: ``PROGRESS`` times the px the look-ahead brings the waypoint closer, the paper's
  collision reward where the look-ahead predicts one (and on a bump), a time cost a decision
  (``TIME``; a Wait ``WAIT_COST``, as it freezes the cart for its wait ticks), and the delivery
  reward (``--delivery-reward``) for the decision that delivered;
- **schedules**: alpha 1 / n(s, a), at least ``ALPHA_MIN``; epsilon from ``EPS0`` times
  ``EPS_DECAY`` a decision, at least ``EPS_MIN``;
- a **bumper reflex**: after a bump it turns away from the nearest object ahead, the same way
  while its moves are cancelled (a cart wedged between two obstacles turns round).

Measured (2026-12-25, 300 s, lockstep in process, contact block, learning from empty tables
during the run itself; one run a seed, seeds 1-3, no intervals yet; reactive = the reactive
controller on the same seeds):

| rung | angle-distance | cardinal | reactive |
|---|---|---|---|
| L0 `lane` | 43, 44, 44 | 44, 44, 44 | 45, 48, 48 |
| L1 `lane-obstacles` | 30, 35, 38 | 35, 34, 39 | 41, 38, 37 |
| L2 `hall` (8 carts) | 44, 56, 65 | 42, 56, 64 | 44, 56, 65 |

What each ingredient did, one run (seed 1, angle-distance): without the time cost L0 gave 4
bags (Wait is a safe harbour: 0 reward against a turn's negative progress); with a reflex that
turned away from the nearest object only when it lay ahead, L1 gave 0 (a cart wedged between
two obstacles, the nearer one behind it, pressed on for ever: every single turn of 10 degrees
is blocked, and the learner did not chain the nine it needs) and the hall 42; without any
reflex the hall gave 4. Next: the ladder's training and evaluation command, the ablation over
10 paired seeds with intervals, the design as a built-in.
"""

from __future__ import annotations

import math

from fleet.agent.protocol import Decision
from fleet.agent.qtable import QTable
from fleet.agent.sarsa import SarsaLearner
from fleet.rules.goal import goal_after, goal_sector
from fleet.wire.actions import KEEP_GOING, N_ACTIONS, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.bids import LOADED

#: The relative actions (indices of the learner's own table).
STEER, VEER_LEFT, VEER_RIGHT, HOLD = 0, 1, 2, 3
SECTORS = 8


class WaypointLearner(SarsaLearner):
    """SARSA over waypoint-relative actions (the module's docstring)."""

    name = "waypoint"
    NEAR, VEER, PROGRESS, TIME, WAIT_COST = 40.0, 45.0, 1.0, 0.5, 5.0
    ALPHA_MIN, EPS0, EPS_MIN, EPS_DECAY = 0.1, 0.2, 0.01, 0.9995

    def __init__(self, config, motion, rng, sensor_range=100.0, qtable=None):
        super().__init__(config.replace(goal=False), motion, rng, sensor_range, None)
        self.k = SECTORS * 2
        n = self.encoder.n_states * self.k
        self.q = qtable if qtable is not None and qtable.n_states == n else QTable(n)
        self.counts = [0] * (n * N_ACTIONS)
        self.eps, self.half = self.EPS0, motion.turn_deg / 2
        # the bumper: whether the last move was cancelled, and the reflex's turn while it lasts (0: none)
        self.bump, self.reflex = False, 0

    def world_action(self, rel: int, gb: float) -> int:
        """The paper's action that a relative one is, with the waypoint at bearing ``gb``."""
        if rel == HOLD:
            return WAIT
        aim = gb - self.VEER if rel == VEER_LEFT else (gb + self.VEER if rel == VEER_RIGHT else gb)
        d = (aim + 180.0) % 360.0 - 180.0
        if -self.half <= d <= self.half:
            return KEEP_GOING
        return TURN_RIGHT if d > 0 else TURN_LEFT

    def goal_state(self, gb: float, gd: float) -> int:
        return goal_sector(gb, SECTORS) * 2 + (1 if gd < self.NEAR else 0)

    def choose(self, s: int) -> int:
        if self.rng.random() < self.eps:
            return self.rng.choice(self.actions)
        q, best, base, table = -math.inf, STEER, s * N_ACTIONS, self.q.q
        for a in (STEER, VEER_LEFT, VEER_RIGHT, HOLD):
            if table[base + a] > q:
                best, q = a, table[base + a]
        return best

    def step(self, bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) -> Decision:
        if job is not None:
            last, self._job = self._job, job
            if last == LOADED and job != LOADED and self._last_i is not None:
                self.q.q[self._last_i] += self._alpha(self._last_i) * self.config.delivery
        gb, gd = (float(goal[0]), float(goal[1])) if goal is not None else (0.0, 0.0)
        enc, motion = self.encoder, self.motion
        rel = self.pending
        if rel is None:
            s0 = enc.transition(bearings, distances, KEEP_GOING, motion, n_obstacles)[0]
            rel = self.pending = self.choose(s0 * self.k + self.goal_state(gb, gd))
        a = self.world_action(rel, gb)
        if self.bump:  # the bumper's reflex: turn away from what it met, one way, until it moves
            self.bump = False
            if not self.reflex:
                ahead = [(d, b) for b, d in zip(bearings, distances) if b <= 90.0 or b >= 270.0]
                self.reflex = TURN_LEFT if not ahead or min(ahead)[1] <= 180.0 else TURN_RIGHT
            a = self.reflex
        else:
            self.reflex = 0
        so, so1, ro = enc.transition(bearings, distances, a, motion, n_obstacles)
        gb1, gd1 = goal_after(gb, gd, a, motion)
        s, s1 = so * self.k + self.goal_state(gb, gd), so1 * self.k + self.goal_state(gb1, gd1)
        r = self.PROGRESS * (gd - gd1) + (enc.contact_reward if ro <= enc.contact_reward else 0.0)
        r -= self.WAIT_COST if a == WAIT else self.TIME
        self._last_r = r
        a1 = self.choose(s1)
        q = self.q.q
        i = self._last_i = s * N_ACTIONS + rel
        self.counts[i] += 1
        q[i] = q[i] + self._alpha(i) * (r + self.config.gamma * q[s1 * N_ACTIONS + a1] - q[i])
        self.pending = a1
        self.q.visits[s] += 1
        self.steps += 1
        self.eps = max(self.EPS_MIN, self.eps * self.EPS_DECAY)
        return Decision(a, r, s, s1)

    def _alpha(self, i: int) -> float:
        return max(self.ALPHA_MIN, 1.0 / self.counts[i]) if self.counts[i] else 1.0

    def bumped(self) -> None:
        self.bump = True
        i, worse = self._last_i, self.encoder.contact_reward
        if i is not None and self._last_r > worse:
            self.q.q[i] += self._alpha(i) * (worse - self._last_r)
            self._last_r = worse
