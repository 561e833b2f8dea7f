"""Tabular SARSA as in the paper's Algorithm 4, with Algorithm 1's exploration, and its kin
(Q-learning, Expected SARSA), on either approach's states, with or without a cart's goal.

The learner sees only its own scan (bearings and distances in its own frame), its own speed
and turn step, and, a goal-directed cart's, its next waypoint; it never sees the world. One
``step`` is one pass of Algorithm 4's loop. It returns the action A whose consequence the
look-ahead just evaluated; the world applies that action (rotation, then translation unless
Wait) before the next scan. The approach's rules (observation, state, look-ahead, reward) are
its encoder's (``fleet.rules``); the goal's are ``fleet.rules.goal``'s.
"""

from __future__ import annotations

import math
import random

from fleet.agent.protocol import Decision, Learner
from fleet.agent.qtable import QTable
from fleet.rules import encoder_of
from fleet.rules.goal import GOAL_SECTORS, goal_after, goal_sector, shaping
from fleet.rules.lookahead import Motion
from fleet.wire.actions import ACTIONS, KEEP_GOING, N_ACTIONS, WAIT
from fleet.wire.bids import LOADED
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import LearnerConfig, greedy_order

__all__ = ["ExpectedSarsaLearner", "QLearner", "SarsaLearner"]

#: ``_decision(Decision, (a, r, s, s1))`` is ``Decision(a, r, s, s1)`` without the Python-level
#: ``__new__`` of a namedtuple (every decision builds one)
_decision = tuple.__new__


class SarsaLearner(Learner):
    """One agent's tabular SARSA learner (Algorithm 4): a ``Learner`` (fleet.agent.protocol).

    The simplest plug-in subclasses this one and overrides ``target``, the value the update
    moves Q(S_t, A) towards: SARSA's is r + gamma Q(S_t+1, A_t+1) (Algorithm 4, line 10); see
    ``QLearner`` and ``ExpectedSarsaLearner`` below. A plug-in must stay pure Python to run in
    the lean agent process (no numpy).

    Goal-directed (``config.goal``: a scenario's carts; ours, not the paper's: docs/paper.md
    27): the approach's state times the goal's sector, the look-ahead moving the goal as it
    moves the obstacles, and the reward the approach's plus ``config.shaping`` times the
    shaping toward the goal (``fleet.rules.goal``), with ``config.delivery`` more for the
    decision that delivered a bag.
    """

    name = "sarsa"

    def __init__(
        self,
        config: LearnerConfig,
        motion: Motion,
        rng: random.Random,
        sensor_range: float = 100.0,
        qtable: QTable | None = None,
    ) -> None:
        super().__init__(config, motion, rng, sensor_range, qtable)
        self.encoder = encoder_of(config, sensor_range)
        #: goal-directed (a scenario's carts): each state also says in which of 8 sectors the goal is
        self.sectors = GOAL_SECTORS if getattr(config, "goal", False) else 1
        n = self.encoder.n_states * self.sectors
        self.q = qtable if qtable is not None else QTable(n)
        if self.q.n_states != n:
            raise ConfigError(
                f"Q-table has {self.q.n_states} states, the {config.approach} encoder"
                f"{' with the goal' if self.sectors > 1 else ''} {n}"
            )
        self.actions = ACTIONS if config.wait_enabled else tuple(a for a in ACTIONS if a != WAIT)
        # the scan order of Algorithm 1's lines 7-11
        self.greedy = greedy_order(config)
        # A: chosen last step, evaluated and applied this step
        self.pending: int | None = None
        # a cart's task at its last decision (the delivery reward), the entry its last update
        # moved, and the approach's part of that update's reward (``bumped``)
        self._job: int | None = None
        self._last_i: int | None = None
        self._last_r = 0.0

    def choose(self, s: int) -> int:
        """Algorithm 1: explore with probability r, else the greedy action (ties: ``config.ties``)."""
        # 1-4
        if self.rng.random() < self.config.exploration:
            return self.rng.choice(self.actions)
        q = -math.inf  # 5
        best = KEEP_GOING  # 6
        base = s * N_ACTIONS
        table = self.q.q
        # 7: in ``greedy_order``; 8: strictly greater; 9
        for a in self.greedy:
            v = table[base + a]
            if v > q:
                best, q = a, v
        return best  # 12

    def step(self, bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) -> Decision:
        """One decision step (the arguments: ``fleet.agent.protocol``): observe, choose, update
        (Algorithm 4's loop).

        ``predicted`` (``--intents-ahead``): where neighbours are expected next tick,
        which the look-ahead adds to the scan as obstacles (the state does not). A
        goal-directed learner's state also says the goal's sector, and its reward adds the
        shaping toward the goal (``fleet.rules.goal``)."""
        if self.sectors > 1 and job is not None and self.config.delivery:
            self._delivered(job)
        a = self.pending
        if a is None:  # 2: select the initial action A on S_t (which no action changes)
            a = self.pending = self.choose(
                self._transition(bearings, distances, n_obstacles, goal, predicted, KEEP_GOING)[0]
            )
        # 4-7, 9: S_t of the sensor readings by (1), (2), the look-ahead of A, its state and
        # reward (Algorithm 2 or 3)
        if self.sectors > 1 or predicted:
            s, s1, r = self._transition(bearings, distances, n_obstacles, goal, predicted, a)
        else:
            s, s1, r = self.encoder.transition(bearings, distances, a, self.motion, n_obstacles)
            self._last_r = r
        a1 = self.choose(s1)  # 8: A_{t+1} by Algorithm 1
        # 10: Q(S, A) moves to the target
        q = self.q.q
        i = self._last_i = s * N_ACTIONS + a
        q[i] = q[i] + self.config.alpha * (self.target(r, s1, a1) - q[i])
        self.pending = a1  # 11: A <- A_{t+1}
        self.q.visits[s] += 1
        self.steps += 1
        return _decision(Decision, (a, r, s, s1))  # 12-13: the world applies A

    def _transition(self, b, d, n_obs, goal, predicted, a: int) -> tuple[int, int, float]:
        """(S_t, S_t+1, R_t+1) for action ``a`` with what the plain path leaves out: predicted
        obstacles added to the look-ahead's scan (after its entries: to the second sensor,
        agents), and the goal's sector and shaping."""
        transition, motion = self.encoder.transition, self.motion
        s, s1, r = transition(b, d, a, motion, n_obs)
        if predicted:
            # the look-ahead's state and reward from the scan with the predicted obstacles
            ahead_b, ahead_d = list(b) + [p[0] for p in predicted], list(d) + [p[1] for p in predicted]
            _, s1, r = transition(ahead_b, ahead_d, a, motion, n_obs)
        self._last_r = r
        k = self.sectors
        if k == 1:
            return s, s1, r
        gb, gd = (float(goal[0]), float(goal[1])) if goal is not None else (0.0, 0.0)
        gb1, gd1 = goal_after(gb, gd, a, self.motion)
        return (
            s * k + goal_sector(gb, k),
            s1 * k + goal_sector(gb1, k),
            r + self.config.shaping * shaping(gd, gd1, self.config.gamma, self.sensor_range),
        )

    def _delivered(self, job: int) -> None:
        """The delivery reward (``config.delivery``, ours: docs/paper.md 27). A cart's bag leaves
        it at its dropoff, so a scan whose task is no longer LOADED after one that was says the
        last decision's action delivered it: that update gets alpha * delivery more, which is
        what the reward r + delivery would have given it (the update is linear in r)."""
        last, self._job = self._job, job
        if last == LOADED and job != LOADED and self._last_i is not None:
            q, i = self.q.q, self._last_i
            q[i] = q[i] + self.config.alpha * self.config.delivery

    def bumped(self) -> None:
        """The world cancelled the move of the last decision's action (``contact = "block"``):
        that decision's reward becomes the approach's contact reward (``fleet.rules``'
        ``CONTACT_REWARD``: Algorithm 2's collision reward, or Algorithm 3's for an object in
        Front) where it was above it, the shaping kept. The update is linear in r, so its entry
        gets alpha times the difference: what the update with that reward would have given it
        (docs/paper.md, interpretation 30)."""
        i, worse = self._last_i, self.encoder.contact_reward
        if i is not None and self._last_r > worse:
            q = self.q.q
            q[i] = q[i] + self.config.alpha * (worse - self._last_r)
            self._last_r = worse

    def target(self, r: float, s1: int, a1: int) -> float:
        """SARSA's: r + gamma Q(S_t+1, A_t+1), the action it will take (on-policy)."""
        return r + self.config.gamma * self.q.q[s1 * N_ACTIONS + a1]


class QLearner(SarsaLearner):
    """Q-learning (Watkins): the same look-ahead and behaviour (Algorithm 1), but the update
    moves towards the best action's value in S_t+1, whichever action is then taken
    (off-policy): r + gamma max_a Q(S_t+1, a)."""

    name = "q-learning"

    def target(self, r: float, s1: int, a1: int) -> float:
        q, base = self.q.q, s1 * N_ACTIONS
        return r + self.config.gamma * max(q[base + a] for a in self.actions)


class ExpectedSarsaLearner(SarsaLearner):
    """Expected SARSA: the update moves towards the value of S_t+1 expected under the
    behaviour policy itself (Algorithm 1: a random action with probability r, else the greedy
    one): r + gamma sum_a pi(a | S_t+1) Q(S_t+1, a)."""

    name = "expected-sarsa"

    def target(self, r: float, s1: int, a1: int) -> float:
        q, base, acts = self.q.q, s1 * N_ACTIONS, self.actions
        eps = self.config.exploration
        # the greedy action's value (whichever wins a tie)
        greedy = max(q[base + a] for a in acts)
        # (fsum: exactly rounded on every Python; sum() of floats changed in 3.12)
        expected = math.fsum(q[base + a] for a in acts) * (eps / len(acts)) + (1.0 - eps) * greedy
        return r + self.config.gamma * expected
