"""Tabular SARSA as in the paper's Algorithm 4, with Algorithm 1's exploration.

The learner sees only its own scan (bearings and distances in its own frame) and its own
speed and turn step; it never sees the world. One ``step`` is one pass of Algorithm 4's
loop. It returns the action A whose consequence the look-ahead just evaluated; the world
applies that action (rotation, then translation unless Wait) before the next scan.
"""

from __future__ import annotations

import math
import random
from collections import namedtuple
from math import floor, sqrt

from fleet.agent.encoders import AngleDistanceEncoder, Motion, _step, distance_reward, encoder_of
from fleet.agent.goals import GOAL_SECTORS, ReactiveController, goal_after, goal_sector, shaping
from fleet.agent.qtable import QTable
from fleet.wire.actions import ACTIONS, KEEP_GOING, N_ACTIONS, WAIT

# the portable arithmetic's constants, for the look-ahead written out in _step_angle_distance
from fleet.wire.arith import (
    _A3,
    _A5,
    _ATAN,
    _C2,
    _C4,
    _C6,
    _DEG_COS,
    _DEG_SIN,
    _S3,
    _S5,
    _S7,
    _STEP,
    ATAN_STEPS,
    D2R,
    R2D,
)
from fleet.wire.bids import LOADED
from fleet.wire.errors import ConfigError, LearnerError
from fleet.wire.learner_config import LearnerConfig, greedy_order
from fleet.wire.messages import MAX_REWARD


def agent_rng(seed: int, agent_id: int) -> random.Random:
    """The learner's own generator, derived from the root seed and its id (stdlib only)."""
    return random.Random(f"fleet:{seed}:agent:{agent_id}")


#: One step's outcome: the action for the world, and the reward and states for the monitor.
Decision = namedtuple("Decision", ["action", "reward", "state", "next_state"])
#: ``_decision(Decision, (a, r, s, s1))`` is ``Decision(a, r, s, s1)`` without the Python-level
#: ``__new__`` of a namedtuple (the hot path builds one per decision)
_decision = tuple.__new__


class SarsaLearner:
    """One agent's learner. ``step(bearings, distances)`` is one iteration of Algorithm 4.

    **The learner interface** (docs/learners.md). Every learner fleet runs, built in or a
    plug-in (``--learner module:Class``), is constructed as
    ``Class(config, motion, rng, sensor_range, qtable=None)`` and has:

    - ``step(bearings, distances) -> Decision``: one decision step on the agent's own scan
      (observe, choose, update), returning the action the world applies;
    - ``q`` (a QTable: the table ``save``/``load`` write and read, the dashboard shows and the
      digest covers), ``steps`` (decision steps taken), ``config``, ``encoder`` and ``rng``.

    The simplest plug-in subclasses this one and overrides ``target``, the value the update
    moves Q(S_t, A) towards: SARSA's is r + gamma Q(S_t+1, A_t+1) (Algorithm 4, line 10); see
    ``QLearner`` and ``ExpectedSarsaLearner`` below. A plug-in must stay pure Python to run in
    the lean agent process (no numpy).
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
        self.config = config
        self.motion = motion
        self.rng = rng
        self.encoder = encoder_of(config, sensor_range)
        self.sensor_range = float(sensor_range)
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
        self.greedy = greedy_order(config)  # the scan order of Algorithm 1's lines 7-11
        self.pending: int | None = None  # A: chosen last step, evaluated and applied this step
        self.steps = 0
        self._moves = tuple(_step(a, motion) for a in range(N_ACTIONS))  # (turn, step) of each action
        self._job: int | None = None  # a cart's task at its last decision (the delivery reward)
        self._last_i: int | None = None  # the table entry the last update moved

    def choose(self, s: int) -> int:
        """Algorithm 1: explore with probability r, else the greedy action (ties: ``config.ties``)."""
        if self.rng.random() < self.config.exploration:  # 1-4
            return self.rng.choice(self.actions)
        q = -math.inf  # 5
        best = KEEP_GOING  # 6
        base = s * N_ACTIONS
        table = self.q.q
        for a in self.greedy:  # 7: in ``greedy_order``
            v = table[base + a]
            if v > q:  # 8: strictly greater
                best, q = a, v  # 9
        return best  # 12

    def fast_step(self):
        """The method that steps this learner on a scan (``bearings, distances``): ``step``
        itself, or, for the paper's angle-distance learner whose ``step`` no subclass replaced,
        the inlined step it would call (one call fewer per decision; steppers cache it)."""
        if (
            type(self).step is SarsaLearner.step
            and self.encoder.__class__ is AngleDistanceEncoder
            and self.sectors == 1
        ):
            return self._step_angle_distance
        return self.step

    def step(
        self,
        bearings: list[float],
        distances: list[float],
        n_obstacles: int | None = None,
        goal: list | None = None,
        predicted: list | None = None,
        job: int | None = None,
    ) -> Decision:
        """One decision step on a scan; ``n_obstacles`` (the second sensor's, only passed when
        the configuration has it): how many of the scan's first entries are obstacles; ``goal``
        (a goal-directed learner's): the bearing and distance of the cart's next waypoint, and
        ``job`` its task (``fleet.wire.bids``: passed with a delivery reward, which it reads);
        ``predicted`` (``--intents-ahead``): [bearing, distance] of where neighbours are expected
        next tick, which the look-ahead adds to the scan as obstacles (the state does not)."""
        if self.sectors > 1:
            if job is not None and self.config.delivery:
                self._delivered(job)
            return self._step_goal(bearings, distances, n_obstacles, goal, predicted)
        if self.encoder.__class__ is AngleDistanceEncoder and n_obstacles is None and predicted is None:
            return self._step_angle_distance(bearings, distances)
        enc = self.encoder
        obs = (
            enc.observe(bearings, distances)
            if n_obstacles is None
            else enc.observe(bearings, distances, n_obstacles)
        )
        #                                                 4: sensor readings d_t, a_t
        s = enc.state(obs)  # 5: S_t by (1), (2)
        if self.pending is None:  # 2: select initial action A
            self.pending = self.choose(s)
        a = self.pending
        nxt = enc.lookahead(
            self._ahead(obs, bearings, distances, n_obstacles, predicted), a, self.motion
        )  # 6-7
        s1 = enc.state(nxt)
        a1 = self.choose(s1)  # 8: A_{t+1} by Algorithm 1
        r = enc.reward(nxt)  # 9: Algorithm 2 or 3
        return self._learn(s, a, r, s1, a1)  # 10-13: the update; the world applies A

    def _ahead(self, obs, bearings, distances, n_obstacles, predicted):
        """What the look-ahead starts from: the observation, or with predicted obstacles the scan
        they are added to (after its entries: to the second sensor, agents)."""
        if not predicted:
            return obs
        b, d = list(bearings) + [p[0] for p in predicted], list(distances) + [p[1] for p in predicted]
        enc = self.encoder
        return enc.observe(b, d) if n_obstacles is None else enc.observe(b, d, n_obstacles)

    def _delivered(self, job: int) -> None:
        """The delivery reward (``config.delivery``, ours: docs/paper.md 27). A cart's bag leaves
        it at its dropoff, so a scan whose task is no longer LOADED after one that was says the
        last decision's action delivered it: that update gets alpha * delivery more, which is
        what the reward r + delivery would have given it (the update is linear in r)."""
        last, self._job = self._job, job
        if last == LOADED and job != LOADED and self._last_i is not None:
            q, i = self.q.q, self._last_i
            q[i] = q[i] + self.config.alpha * self.config.delivery

    def _learn(self, s: int, a: int, r: float, s1: int, a1: int) -> Decision:
        """Algorithm 4's lines 10-13: Q(S, A) moves to the target, A <- A_{t+1}."""
        q = self.q.q
        i = self._last_i = s * N_ACTIONS + a
        q[i] = q[i] + self.config.alpha * (self.target(r, s1, a1) - q[i])  # 10
        self.pending = a1  # 11: A <- A_{t+1}
        self.q.visits[s] += 1
        self.steps += 1
        return _decision(Decision, (a, r, s, s1))  # 12-13

    def _step_angle_distance(self, bearings: list[float], distances: list[float]) -> Decision:
        """``step`` with AngleDistanceEncoder's observe, state, lookahead and reward written
        inline: the same operations in the same order, without their calls and namedtuples
        (a quarter of a step's time; tests/agent/test_learner.py compares both, bit for bit)."""
        enc = self.encoder
        rng_, h, w = enc.sensor_range, enc.h, enc.w
        ang, dist, seen = 0.0, rng_, False  # observe: the nearest object, if any
        if distances:
            d = min(distances)
            if d < rng_:
                ang, dist, seen = bearings[distances.index(d)], d, True
        ai, di = int(ang / 360.0 * (h - 1)), int(min(dist, rng_) / rng_ * (w - 1))  # state: (1), (2)
        s = (ai if 0 <= ai < h else (0 if ai < 0 else h - 1)) * w + (
            di if 0 <= di < w else (0 if di < 0 else w - 1)
        )
        a = self.pending
        if a is None:
            a = self.pending = self.choose(s)
        if seen and a != WAIT:  # lookahead: (3), (4); Wait keeps the observation
            turn, v = self._moves[a]
            # encoders._relative(ang, dist, turn, v) with arith's cos_sin_deg and atan2_deg
            # written out: the same operations in the same order (tests/agent/test_learner.py)
            t = (ang - turn) % 360.0
            k = floor(t + 0.5)
            x = (t - k) * D2R
            z = x * x
            sn = x + x * (z * (_S3 + z * (_S5 + z * _S7)))
            cs = 1.0 + z * (_C2 + z * (_C4 + z * _C6))
            ck, sk = _DEG_COS[k], _DEG_SIN[k]
            ox = dist * (ck * cs - sk * sn) - v  # D_{t+1} = O - (x, y)_{t+1}      (3)
            oy = dist * (sk * cs + ck * sn)
            dist = sqrt(ox * ox + oy * oy)  # (4)
            if ox == 0.0 and oy == 0.0:
                ang = 0.0
            else:
                ax, ay = abs(ox), abs(oy)
                if ay > ax:
                    t = ax / ay
                else:
                    t = ay / (ax if ax != 0.0 else 1.0)
                k = floor(t * ATAN_STEPS + 0.5)
                c = k * _STEP
                u = (t - c) / (1.0 + t * c)
                z = u * u
                r = (_ATAN[k] + (u + u * (z * (_A3 + z * _A5)))) * R2D
                if ay > ax:
                    r = 90.0 - r
                if ox < 0.0:
                    r = 180.0 - r
                ang = -r if oy < 0.0 else r
                if ang < 0.0:
                    ang += 360.0
                if ang >= 360.0:
                    ang = 0.0
            if dist >= rng_:
                ang, dist = 0.0, rng_
        ai, di = int(ang / 360.0 * (h - 1)), int(min(dist, rng_) / rng_ * (w - 1))
        s1 = (ai if 0 <= ai < h else (0 if ai < 0 else h - 1)) * w + (
            di if 0 <= di < w else (0 if di < 0 else w - 1)
        )
        a1 = self.choose(s1)
        r = distance_reward(dist)  # Algorithm 2
        q = self.q.q
        i = s * N_ACTIONS + a
        q[i] = q[i] + self.config.alpha * (self.target(r, s1, a1) - q[i])
        self.pending = a1
        self.q.visits[s] += 1
        self.steps += 1
        return _decision(Decision, (a, r, s, s1))

    def _step_goal(self, bearings, distances, n_obstacles, goal, predicted=None) -> Decision:
        """``step`` of a goal-directed learner (ours, not the paper's: docs/paper.md 27): the
        approach's state times the goal's sector (``goal_sector``), the look-ahead moving the goal
        as it moves the obstacles (``goal_after``), and the reward the approach's plus
        potential-based shaping toward the goal (``shaping``, weighted by ``config.shaping``),
        which does not change which policy is optimal (Ng, Harada and Russell 1999)."""
        enc, k = self.encoder, self.sectors
        obs = (
            enc.observe(bearings, distances)
            if n_obstacles is None
            else enc.observe(bearings, distances, n_obstacles)
        )
        gb, gd = (float(goal[0]), float(goal[1])) if goal is not None else (0.0, 0.0)
        s = enc.state(obs) * k + goal_sector(gb, k)
        if self.pending is None:
            self.pending = self.choose(s)
        a = self.pending
        nxt = enc.lookahead(self._ahead(obs, bearings, distances, n_obstacles, predicted), a, self.motion)
        gb1, gd1 = goal_after(gb, gd, a, self.motion)
        s1 = enc.state(nxt) * k + goal_sector(gb1, k)
        a1 = self.choose(s1)
        r = enc.reward(nxt) + self.config.shaping * shaping(gd, gd1, self.config.gamma, self.sensor_range)
        return self._learn(s, a, r, s1, a1)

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
        greedy = max(q[base + a] for a in acts)  # the greedy action's value (whichever wins a tie)
        # (fsum: exactly rounded on every Python; sum() of floats changed in 3.12)
        expected = math.fsum(q[base + a] for a in acts) * (eps / len(acts)) + (1.0 - eps) * greedy
        return r + self.config.gamma * expected


class ReactiveLearner(SarsaLearner):
    """The baggage carts' baseline with no learning (issue 31, item 4): ``ReactiveController``
    (head for the goal, turn away from the nearest object ahead, wait when blocked) behind the
    learner interface. Its table is never written (all zeros: the digest covers it as any);
    its reward is 0. It needs the goal reading (a scenario with stations)."""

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
        self.controller = ReactiveController(motion, config.wait_enabled)

    def fast_step(self):
        return self.step

    def step(
        self,
        bearings: list[float],
        distances: list[float],
        n_obstacles: int | None = None,
        goal: list | None = None,
        predicted: list | None = None,
        job: int | None = None,
    ) -> Decision:
        a = self.controller.decide(bearings, distances, float(goal[0]) if goal is not None else 0.0)
        self.steps += 1
        return Decision(a, 0.0, 0, 0)


#: The learners fleet ships, by the name ``--learner`` takes.
LEARNERS = {c.name: c for c in (SarsaLearner, QLearner, ExpectedSarsaLearner, ReactiveLearner)}
#: Those that read the goal reading (a scenario's carts), whatever ``goal`` says.
GOAL_LEARNERS = ("reactive",)


def learner_class(name: str):
    """The learner class ``name`` names: a built-in (``sarsa``, ``q-learning``,
    ``expected-sarsa``) or ``module:Class`` (a plug-in, imported here); ConfigError if not."""
    if name in LEARNERS:
        return LEARNERS[name]
    module, sep, cls = name.partition(":")
    dotted = all(part.isidentifier() for part in module.split("."))
    if not sep or not module or not cls or not dotted or not cls.isidentifier():
        raise ConfigError(
            f"learner must be one of {', '.join(LEARNERS)} or module:Class (a dotted module name and "
            f"a class name), got {name!r}"
        )
    import importlib  # lazy: kept off the lean agent process

    try:
        found = getattr(importlib.import_module(module), cls)
    except Exception as e:  # a plug-in's import may raise anything: one line, not a traceback
        raise ConfigError(f"cannot load learner {name!r}: {type(e).__name__}: {e}") from None
    if not callable(getattr(found, "step", None)):
        raise ConfigError(f"learner {name!r} has no step(bearings, distances) method")
    return found


def build_learner(world: dict, config: LearnerConfig, agent_id: int) -> SarsaLearner:
    """The learner of agent ``agent_id`` in a world of configuration ``world`` (the world's
    ``config`` reply, or ``WorldConfig.to_dict()``): its body's motion and sensor range, and
    its own generator from the root seed. Every runner makes its learners here; a plug-in
    comes held by a PluginGuard."""
    cls = learner_class(config.learner)
    learner = cls(
        config,
        Motion(float(world["speed"]), float(world["turn_deg"])),
        agent_rng(int(world["seed"]), agent_id),
        float(world["sensor_range"]),
    )
    return learner if cls in LEARNERS.values() else PluginGuard(learner, config.learner, agent_id)


class PluginGuard:
    """A plug-in learner held to what every learner answers: its ``step`` must return a
    Decision whose action is one of the four, whose reward is finite within MAX_REWARD and
    whose state is an index of its table. Anything else, or an exception, is a LearnerError
    of one line naming the agent, the plug-in and the step (its process stops with it, instead
    of a traceback a decision). The rest of the learner (its table, steps, generator) is the
    plug-in's own."""

    def __init__(self, inner, name: str, agent_id: int) -> None:
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_aid", agent_id)

    def step(self, *scan) -> Decision:
        inner = self._inner
        try:
            dec = inner.step(*scan)
            a, r, s = dec.action, dec.reward, dec.state
        except Exception as e:  # a plug-in may raise anything: one line, not a traceback
            raise self._failed(f"{type(e).__name__}: {e}") from None
        q = getattr(inner, "q", None)
        most = q.n_states if q is not None and hasattr(q, "n_states") else 1 << 31
        if not (type(a) is int and a in ACTIONS):
            raise self._failed(f"action {a!r} is not one of {list(ACTIONS)}")
        if not (isinstance(r, (int, float)) and math.isfinite(r) and -MAX_REWARD <= r <= MAX_REWARD):
            raise self._failed(f"reward {r!r} is not a finite number within {MAX_REWARD:g}")
        if not (type(s) is int and 0 <= s < most):
            raise self._failed(f"state {s!r} is not an index of its table (0 to {most - 1})")
        return dec

    def fast_step(self):
        """The guarded ``step`` itself (never the plug-in's own fast path: the guard would be bypassed)."""
        return self.step

    def _failed(self, what: str) -> LearnerError:
        steps = getattr(self._inner, "steps", "?")
        return LearnerError(
            f"agent {self._aid}: the plug-in learner {self._name} failed at step {steps}: {what[:200]}"
        )

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def __setattr__(self, name, value) -> None:
        setattr(self._inner, name, value)


def load_initial(learner: SarsaLearner, path) -> dict | None:
    """Start ``learner`` from the Q-table file ``path`` if there is one; returns the file's meta
    (None: no file). QTableError if the file is corrupt or does not fit the learner."""
    from pathlib import Path  # lazy: kept off the lean agent process

    if path is None or not (Path(path).exists() or Path(path).is_symlink()):
        return None  # (a dangling link is not "no table": QTable.load says what it is)
    # (a goal-directed learner's table is the encoder's states times the goal's sectors)
    n = learner.q.n_states if isinstance(getattr(learner, "q", None), QTable) else learner.encoder.n_states
    learner.q, meta = QTable.load(path, learner.config.approach, n)
    return meta


def check_initial_tables(directory, config: LearnerConfig, ids, sensor_range: float = 100.0) -> int:
    """Read every ``agent-<id>.qtable`` of ``directory`` the run would start from, before any
    process starts: QTableError names the first that is corrupt or does not fit. Returns how
    many there are."""
    from pathlib import Path  # lazy: kept off the lean agent process

    n_states = encoder_of(config, sensor_range).n_states * (
        GOAL_SECTORS if getattr(config, "goal", False) else 1
    )
    found = 0
    for aid in ids:
        path = Path(directory) / f"agent-{aid}.qtable"
        if path.exists() or path.is_symlink():
            QTable.load(path, config.approach, n_states)
            found += 1
    return found
