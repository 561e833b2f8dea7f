"""Many SARSA learners stepped at once with numpy: a learner host's fast path.

Bit for bit the learners of ``fleet.agent.sarsa`` (the tests compare them step by step): each
learner keeps its own generator, drawn in the same order; greedy choices and the update are
computed with the same IEEE operations in the same order, only over arrays, and the approach's
observations, states, look-ahead and rewards are the array forms of ``fleet.rules``, which give
their scalar forms' bits. Supported: the angle-distance approach, and the
cardinal approach with the paper's look-ahead; other configurations use the scalar learners.

numpy is for learner hosts (gateway computers); the one-learner agent process stays lean
and never imports this module.
"""

from __future__ import annotations

import random

# OpenSSL's: 5x CPython's builtin one here (a host may afford its RSS)
from hashlib import sha256

import numpy as np

from fleet.agent.carry import ScalarStepper
from fleet.agent.qtable import QTable
from fleet.rules import angle_distance, cardinal, make_encoder
from fleet.rules.goal import goals_after_array, sectors_array, shaping_array
from fleet.rules.lookahead import Motion, moves
from fleet.wire.actions import ACTIONS, KEEP_GOING, N_ACTIONS, WAIT
from fleet.wire.bids import LOADED
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import GOAL_SECTORS, LearnerConfig, greedy_order

__all__ = [
    "BATCH_MIN",
    "BATCH_MODES",
    "BatchLearners",
    "BatchStepper",
    "keep_scans",
    "stepper_of",
    "supports",
    "use_batch",
]

_RANDOM = random.Random.random


#: From this many learners on, a process that carries many learners (a learner host, the
#: in-process runner, fleet.env's Cart-v0) steps them with numpy when it can (the break-even:
#: docs/performance.md, "Figures that code comments used to carry").
BATCH_MIN = 32
BATCH_MODES = ("auto", "on", "off")


def use_batch(mode: str, n_learners: int, config: LearnerConfig) -> bool:
    """Whether ``n_learners`` learners of ``config`` are stepped by BatchLearners under ``--batch
    mode`` (auto: from BATCH_MIN on, where supported); ConfigError for a bad mode, or for ``on``
    where no batch learner exists."""

    if mode not in BATCH_MODES:
        raise ConfigError(f"--batch must be auto, on or off, got {mode!r}")
    if mode == "on" and not supports(config):
        raise ConfigError(
            f"--batch on: no batch learners for {config.learner} with {config.approach} and the "
            f"{config.lookahead} look-ahead"
        )
    return mode == "on" or (mode == "auto" and n_learners >= BATCH_MIN and supports(config))


def keep_scans(keep: np.ndarray, counts: np.ndarray, fb: np.ndarray, fd: np.ndarray):
    """The flat scans (counts, bearings, distances) of the scans ``keep`` (a boolean mask) only."""
    entries = np.repeat(keep, counts)
    return counts[keep], fb[entries], fd[entries]


def supports(config: LearnerConfig) -> bool:
    """Whether batch learners exist for ``config``: SARSA, either approach (cardinal with the
    paper's look-ahead and its 16 states), goal-directed or not. Other learners (plug-ins,
    Q-learning, the reactive controller...), finer partitions and the second sensor are stepped
    one by one."""
    return (
        config.learner == "sarsa"
        and not config.intents_ahead
        and (
            config.approach == "angle-distance"
            or (
                config.approach == "cardinal"
                and config.lookahead == "paper"
                and config.partitions == 4
                and config.levels == 2
                and not config.second_sensor
            )
        )
    )


class BatchLearners:
    """``n`` learners of one configuration; ``step(rows, n, b, d)`` is one Algorithm 4 step
    for the learners ``rows``, given their scans flat (``n[k]`` entries each)."""

    def __init__(
        self,
        config: LearnerConfig,
        motion: Motion,
        rngs: list[random.Random],
        sensor_range: float = 100.0,
        qtables: list[QTable] | None = None,
    ) -> None:
        if not supports(config):
            raise ValueError(f"no batch learner for {config.approach} with the {config.lookahead} look-ahead")
        self.config = config
        self.motion = motion
        self.rngs = rngs
        self.encoder = make_encoder(
            config.approach, sensor_range, config.lookahead, config.angle_bins, config.distance_bins
        )
        #: goal-directed (a scenario's carts): each state times the goal's sector (SarsaLearner)
        self.sectors = GOAL_SECTORS if config.goal else 1
        n, ns = len(rngs), self.encoder.n_states * self.sectors
        self.n_states = ns
        self.job = np.full(n, -1, dtype=np.int64)  # each cart's task at its last decision (delivery reward)
        self.last_i = np.full(n, -1, dtype=np.int64)  # the entry s * 4 + a its last update moved
        self.last_r = np.zeros(n)  # the approach's part of that update's reward (``bumped``)
        self.q = np.zeros((n, ns, N_ACTIONS))
        self.visits = np.zeros((n, ns), dtype=np.int64)
        for k, t in enumerate(qtables or []):
            if t is not None:
                self.q[k] = np.array(t.q, dtype=float).reshape(ns, N_ACTIONS)
                self.visits[k] = t.visits
        self.pending = np.full(n, -1, dtype=np.int64)  # A of Algorithm 4; -1: none chosen yet
        self.steps = np.zeros(n, dtype=np.int64)
        self.actions = ACTIONS if config.wait_enabled else tuple(a for a in ACTIONS if a != WAIT)
        self.greedy = greedy_order(config)  # Algorithm 1's scan order (ties)
        self._greedy = np.array(self.greedy, dtype=np.int64)
        self._greedy_is_codes = list(self.greedy) == list(range(N_ACTIONS))  # (no reordering needed)
        # (turn in degrees, step) of each action code
        self._turn, self._v = (np.array([m[i] for m in moves(motion)]) for i in range(2))
        self.sensor_range = float(sensor_range)
        self._mine_of, self._mine = None, []  # the rows of the last _choose, and their generators

    # ------------------------------------------------------------------ parts
    def _choose_one(self, learner: int, s: int) -> int:
        """Algorithm 1 for one learner (SarsaLearner.choose)."""
        rng = self.rngs[learner]
        if rng.random() < self.config.exploration:
            return rng.choice(self.actions)
        row = self.q[learner, s]
        best, q = KEEP_GOING, -np.inf
        for a in self.greedy:
            if row[a] > q:
                best, q = a, row[a]
        return best

    def _choose(self, rows: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Algorithm 1 for many learners: one draw each, a second one for those exploring."""
        r = self.config.exploration
        if rows is not self._mine_of:  # (a host's rows are one array while its agents stay the same)
            rngs = self.rngs
            self._mine_of, self._mine = rows, list(map(rngs.__getitem__, rows.tolist()))
        mine = self._mine
        u = np.fromiter(map(_RANDOM, mine), float, len(mine))
        # the first maximum in Algorithm 1's scan order (a strict > keeps the first of tied actions)
        if self._greedy_is_codes:
            out = np.argmax(self.q[rows, s], axis=1)
        else:
            out = self._greedy[np.argmax(self.q[rows, s][:, self._greedy], axis=1)]
        for j in np.nonzero(u < r)[0].tolist():
            out[j] = mine[j].choice(self.actions)
        return out

    def _delivered(self, rows: np.ndarray, jobs) -> None:
        """SarsaLearner._delivered for each learner: alpha * delivery more for the last update
        of those whose task was LOADED and is not now."""
        now = np.asarray(jobs, dtype=np.int64)
        last, self.job[rows] = self.job[rows], now
        li = self.last_i[rows]
        hit = (last == LOADED) & (now != LOADED) & (li >= 0)
        if hit.any():
            q = self.q.reshape(len(self.q), -1)
            r, i = rows[hit], li[hit]
            q[r, i] = q[r, i] + self.config.alpha * self.config.delivery

    def bumped(self, rows: np.ndarray) -> None:
        """SarsaLearner.bumped for each learner of ``rows``: the last update's reward brought
        down to the approach's contact reward, by alpha times the difference."""
        li = self.last_i[rows]
        worse = self.encoder.contact_reward
        hit = (li >= 0) & (self.last_r[rows] > worse)
        if hit.any():
            q = self.q.reshape(len(self.q), -1)
            r, i = rows[hit], li[hit]
            q[r, i] = q[r, i] + self.config.alpha * (worse - self.last_r[r])
            self.last_r[r] = worse

    # ------------------------------------------------------------------ the step
    def step(
        self, rows: np.ndarray, counts: np.ndarray, fb: np.ndarray, fd: np.ndarray, goals=None, jobs=None
    ):
        """Step learners ``rows`` (distinct indices, an array the caller does not change
        afterwards: the same array again reuses what was looked up for it) on their scans (and,
        goal-directed, their goal readings, [bearing, distance] each, and with a delivery
        reward their tasks); returns (actions, rewards, states) as lists, in the order of ``rows``."""
        is_cardinal = self.config.approach == "cardinal"
        k, R = len(rows), self.sensor_range
        if is_cardinal:
            c = cardinal.partition_counts(counts, fb)
            s = cardinal.states_array(c)
        else:
            angle, dist, seen = angle_distance.nearest_array(counts, fb, fd, R)
            s = angle_distance.states_array(angle, dist, self.encoder.h, self.encoder.w, R)
        if self.sectors > 1:
            if jobs is not None and self.config.delivery:
                self._delivered(rows, jobs)
            g = np.asarray(goals, dtype=np.float64).reshape(k, 2)
            gb, gd = g[:, 0].copy(), g[:, 1].copy()
            s = s * self.sectors + sectors_array(gb, self.sectors)
        fresh = np.nonzero(self.pending[rows] < 0)[0]
        # Algorithm 4, line 2: the initial A
        for j in fresh.tolist():
            self.pending[rows[j]] = self._choose_one(int(rows[j]), int(s[j]))
        a = self.pending[rows]
        if is_cardinal:
            nxt = cardinal.rotated_array(c, a)
            s1 = cardinal.states_array(nxt)
            r = cardinal.rewards_array(nxt[:, 0])
        else:
            a1_ang, d1 = angle_distance.lookahead_array(angle, dist, seen, a, self._turn, self._v, R)
            s1 = angle_distance.states_array(a1_ang, d1, self.encoder.h, self.encoder.w, R)
            r = angle_distance.rewards_array(d1)
        self.last_r[rows] = r
        # the goal moves as the obstacles do (Wait: where it is), and the shaping toward it
        if self.sectors > 1:
            gb1, gd1 = goals_after_array(gb, gd, a, self._turn, self._v)
            s1 = s1 * self.sectors + sectors_array(gb1, self.sectors)
            r = r + self.config.shaping * shaping_array(gd, gd1, self.config.gamma, R)
        a1 = self._choose(rows, s1)
        alpha, gamma = self.config.alpha, self.config.gamma
        q = self.q
        qa = q[rows, s, a]
        q[rows, s, a] = qa + alpha * (r + gamma * q[rows, s1, a1] - qa)
        self.last_i[rows] = s * N_ACTIONS + a
        self.pending[rows] = a1
        self.visits[rows, s] += 1
        self.steps[rows] += 1
        return a.tolist(), r.tolist(), s.tolist()

    def digest_and_coverage(self, k: int) -> tuple[bytes, int]:
        """QTable.digest() and .coverage() of learner k, without building its lists (its float64
        rows, little-endian, are the bytes QTable.digest hashes)."""
        return (
            sha256(self.q[k].astype("<f8", copy=False).tobytes()).digest(),
            int(np.count_nonzero(self.visits[k])),
        )

    def qtable(self, k: int) -> QTable:
        """A copy of learner k's table as the scalar learners keep it."""
        return QTable(self.n_states, self.q[k].ravel().tolist(), self.visits[k].tolist())


class BatchStepper:
    """Learners stepped together by BatchLearners (``fleet.agent.carry.ScalarStepper``'s
    interface): the learners hand their generators and tables to the batch, which holds the
    tables from then on."""

    name = "batch (numpy)"

    def __init__(self, config: LearnerConfig, learners: dict, sensor_range: float) -> None:
        order = list(learners.values())
        self.learners = learners
        self.rows = {aid: k for k, aid in enumerate(learners)}
        self.batch = BatchLearners(
            config, order[0].motion, [lr.rng for lr in order], float(sensor_range), [lr.q for lr in order]
        )
        for lr in order:
            lr.q = None  # the batch holds the table now
        self.second_sensor = False  # (no batch learner reads it: ``supports``)
        self._ids, self._rows = None, None  # the last tick's ids and their rows

    def scans(self, m: dict, ok: list[bool]) -> tuple:
        """The scans of an ``hsense`` message that ``ok`` keeps, flat, as arrays."""
        fb, fd = np.frombuffer(m["b"], dtype="<f8"), np.frombuffer(m["d"], dtype="<f8")
        cnt = np.array(m["n"], dtype=np.int64)
        if all(ok):
            return m["ids"], cnt, fb, fd, None
        cnt, fb, fd = keep_scans(np.array(ok, dtype=bool), cnt, fb, fd)
        return [aid for aid, good in zip(m["ids"], ok) if good], cnt, fb, fd, None

    def step(
        self, ids: list, counts, fb, fd, n_obstacles=None, goals=None, jobs=None, bumps=None
    ) -> tuple[list, list, list]:
        if not ids:
            return [], [], []
        if ids != self._ids:  # (the same deciders as last tick, most ticks: the same rows array)
            rows = self.rows
            self._ids, self._rows = list(ids), np.fromiter(map(rows.__getitem__, ids), np.int64, len(ids))
        if bumps is not None:  # (a contact's reward, before the next decision: ScalarStepper's)
            hit = np.asarray(bumps, dtype=bool)
            if hit.any():
                self.batch.bumped(self._rows[hit])
        return self.batch.step(
            self._rows,
            np.asarray(counts, dtype=np.int64),
            np.asarray(fb, dtype=np.float64),
            np.asarray(fd, dtype=np.float64),
            goals,
            jobs,
        )

    def table(self, aid: int) -> QTable:
        return self.batch.qtable(self.rows[aid])

    def digest(self, aid: int) -> tuple[bytes, int]:
        return self.batch.digest_and_coverage(self.rows[aid])

    def steps(self, aid: int) -> int:
        return int(self.batch.steps[self.rows[aid]])


def stepper_of(learners: dict, config: LearnerConfig, sensor_range: float, batch: str = "auto"):
    """The stepper for ``learners`` (id -> learner, built one by one with their initial tables
    loaded): BatchStepper where ``use_batch(batch, ...)`` says so, else the scalar one."""
    if learners and use_batch(batch, len(learners), config):
        return BatchStepper(config, learners, sensor_range)
    return ScalarStepper(learners, bool(config.second_sensor))
