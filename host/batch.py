"""Many SARSA learners stepped at once with numpy: a learner host's fast path.

Bit for bit the learners of `agent.learner` (the tests compare them step by step): each
learner keeps its own generator, drawn in the same order; observations, states, greedy
choices, rewards and the update are computed with the same IEEE operations in the same order,
only over arrays. The look-ahead's trigonometry (formulas 3 and 4) is fleet.wire.arith's
portable one, whose array form gives the scalar form's bits (libm's and numpy's functions
differ between machines). Supported: the angle-distance approach, and the
cardinal approach with the paper's look-ahead; other configurations use the scalar learners.

numpy is for learner hosts (gateway computers); the one-learner agent process stays lean
and never imports this module.
"""

from __future__ import annotations

import random
from hashlib import sha256  # OpenSSL's: 5x CPython's builtin one here (a host may afford its RSS)

import numpy as np

from fleet.agent.carry import ScalarStepper
from fleet.agent.encoders import Motion, _step, make_encoder
from fleet.agent.qtable import QTable
from fleet.wire.actions import ACTIONS, KEEP_GOING, N_ACTIONS, WAIT
from fleet.wire.arith import ArrayMath
from fleet.wire.bids import LOADED
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import GOAL_SECTORS, LearnerConfig, greedy_order

_RANDOM = random.Random.random
_MATH = ArrayMath(np)
_LEFT_TURN = [3, 0, 1, 2]  # Fig. 5: a left turn brings Left to the Front (F, R, B, L) <- (L, F, R, B)
_RIGHT_TURN = [1, 2, 3, 0]  # a right turn brings Right to the Front: (R, B, L, F)


# ---------------------------------------------------------------------- the encoders, vectorised
# (the scalar encoders of fleet.agent.encoders over many flat scans at once, bit for bit; the
# learner hosts and the environments of fleet.env use them)


def nearest_objects(counts: np.ndarray, fb: np.ndarray, fd: np.ndarray, sensor_range: float):
    """(angle, distance, seen) of each scan's nearest object (AngleDistanceEncoder.observe): the
    scans flat, ``counts[k]`` entries each; nothing in range: angle 0, the range, not seen."""
    k = len(counts)
    angle = np.zeros(k)
    dist = np.full(k, float(sensor_range))
    seen = np.zeros(k, dtype=bool)
    nonempty = np.nonzero(counts)[0]
    if len(nonempty):
        starts = (np.cumsum(counts) - counts)[nonempty]
        dmin = np.minimum.reduceat(fd, starts)
        row_of = np.repeat(np.arange(len(nonempty)), counts[nonempty])
        at_min = np.flatnonzero(fd == dmin[row_of])
        rows_at = row_of[at_min]  # (ascending: each row's minima in order, every row has one)
        first = np.empty(len(at_min), dtype=bool)
        first[:1] = True
        np.not_equal(rows_at[1:], rows_at[:-1], out=first[1:])
        kmin = at_min[first]  # the first minimum of each row, as min() keeps
        ok = dmin < sensor_range
        rows = nonempty[ok]
        angle[rows], dist[rows], seen[rows] = fb[kmin[ok]], dmin[ok], True
    return angle, dist, seen


def angle_distance_states(
    angle: np.ndarray, dist: np.ndarray, h: int, w: int, sensor_range: float
) -> np.ndarray:
    """Formulas (1) and (2), truncated and clamped: a' * W + d' (AngleDistanceEncoder.state).
    Clamped before the truncation, which gives the same index for every finite value and keeps
    a huge one (a forged scan's) from overflowing the cast."""
    a = np.clip(angle / 360.0 * (h - 1), 0, h - 1).astype(np.int64)
    d = np.clip(np.minimum(dist, sensor_range) / sensor_range * (w - 1), 0, w - 1).astype(np.int64)
    return a * w + d


def partition_counts(counts: np.ndarray, fb: np.ndarray) -> np.ndarray:
    """Objects per cardinal partition (Front, Right, Rear, Left) of each scan: shape (k, 4)."""
    k = len(counts)
    row_of = np.repeat(np.arange(k), counts)
    part = (((fb + 45.0) % 360.0) // 90.0).astype(np.int64) % 4
    return np.bincount(row_of * 4 + part, minlength=4 * k).reshape(k, 4)


def cardinal_states(c: np.ndarray) -> np.ndarray:
    """Fig. 3's index of presence bits, Front the most significant (CardinalEncoder.state)."""
    bits = (c > 0).astype(np.int64)
    return (bits[:, 0] << 3) | (bits[:, 1] << 2) | (bits[:, 2] << 1) | bits[:, 3]


#: From this many learners on, a process that carries many learners (a learner host, the
#: in-process runner, fleet.env's Cart-v0) steps them with numpy when it can: the measured
#: break-even is about 25 (docs/performance.md).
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


def distance_rewards(d: np.ndarray) -> np.ndarray:
    """``fleet.agent.encoders.distance_reward`` (Algorithm 2) of each distance."""
    return np.where(d < 10, -10.0, np.where(d < 20, 10.0, d))


def front_rewards(front: np.ndarray) -> np.ndarray:
    """``fleet.agent.encoders.front_reward`` (Algorithm 3) of each count of objects in Front."""
    return np.where(front > 0, -front.astype(float), 5.0)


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
        moves = [_step(a, motion) for a in ACTIONS]  # (turn in degrees, step) of each action code
        self._turn, self._v = (np.array([m[i] for m in moves]) for i in range(2))
        self.sensor_range = float(sensor_range)
        self._mine_of, self._mine = None, []  # the rows of the last _choose, and their generators

    # ------------------------------------------------------------------ parts
    def _angle_distance_obs(self, counts: np.ndarray, fb: np.ndarray, fd: np.ndarray):
        return nearest_objects(counts, fb, fd, self.sensor_range)

    def _angle_distance_state(self, angle: np.ndarray, dist: np.ndarray) -> np.ndarray:
        return angle_distance_states(angle, dist, self.encoder.h, self.encoder.w, self.sensor_range)

    @staticmethod
    def _cardinal_state(c: np.ndarray) -> np.ndarray:
        return cardinal_states(c)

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

    def _sector(self, bearing: np.ndarray) -> np.ndarray:
        """fleet.agent.goals.goal_sector of each bearing (the same operations)."""
        width = 360.0 / self.sectors
        k = (((bearing + width / 2) % 360.0) / width).astype(np.int64)
        return np.where(k < self.sectors, k, 0)

    def _relative(self, b: np.ndarray, d: np.ndarray, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """fleet.agent.encoders._relative of each point (b, d) after each action (none a Wait)."""
        c, sn = _MATH.cos_sin_deg(b - self._turn[act])
        ox = d * c - self._v[act]
        oy = d * sn
        dd = np.sqrt(ox * ox + oy * oy)
        ang = _MATH.atan2_deg(oy, ox)
        ang[ang < 0.0] += 360.0
        ang[ang >= 360.0] = 0.0
        ang[(ox == 0.0) & (oy == 0.0)] = 0.0  # on the point itself: bearing 0
        return ang, dd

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

    # ------------------------------------------------------------------ the step
    def step(
        self, rows: np.ndarray, counts: np.ndarray, fb: np.ndarray, fd: np.ndarray, goals=None, jobs=None
    ):
        """Step learners ``rows`` (distinct indices, an array the caller does not change
        afterwards: the same array again reuses what was looked up for it) on their scans (and,
        goal-directed, their goal readings, [bearing, distance] each, and with a delivery
        reward their tasks); returns (actions, rewards, states) as lists, in the order of ``rows``."""
        cardinal = self.config.approach == "cardinal"
        k = len(rows)
        if cardinal:
            c = partition_counts(counts, fb)
            s = cardinal_states(c)
        else:
            angle, dist, seen = self._angle_distance_obs(counts, fb, fd)
            s = self._angle_distance_state(angle, dist)
        if self.sectors > 1:
            if jobs is not None and self.config.delivery:
                self._delivered(rows, jobs)
            g = np.asarray(goals, dtype=np.float64).reshape(k, 2)
            gb, gd = g[:, 0].copy(), g[:, 1].copy()
            s = s * self.sectors + self._sector(gb)
        fresh = np.nonzero(self.pending[rows] < 0)[0]
        for j in fresh.tolist():  # Algorithm 4, line 2: the initial A
            self.pending[rows[j]] = self._choose_one(int(rows[j]), int(s[j]))
        a = self.pending[rows]
        if cardinal:
            nxt = c.copy()
            left, right = a == 1, a == 2
            nxt[left] = c[left][:, _LEFT_TURN]
            nxt[right] = c[right][:, _RIGHT_TURN]
            s1 = self._cardinal_state(nxt)
            front = nxt[:, 0]
            r = front_rewards(front)
        else:
            R = self.sensor_range
            a1_ang = np.zeros(k)
            d1 = np.full(k, R)
            wait = seen & (a == WAIT)  # Wait: the prediction is the observation
            a1_ang[wait], d1[wait] = angle[wait], dist[wait]
            js = np.nonzero(seen & (a != WAIT))[0]
            if len(js):  # formulas (3) and (4) for those that see
                ang, dd = self._relative(angle[js], dist[js], a[js])
                keep = dd < R
                a1_ang[js[keep]], d1[js[keep]] = ang[keep], dd[keep]
            s1 = self._angle_distance_state(a1_ang, d1)
            r = distance_rewards(d1)
        if self.sectors > 1:  # the goal moves as the obstacles do (goal_after; Wait: where it is)
            gb1, gd1 = gb.copy(), gd.copy()
            moving = np.nonzero(a != WAIT)[0]
            if len(moving):
                gb1[moving], gd1[moving] = self._relative(gb[moving], gd[moving], a[moving])
            s1 = s1 * self.sectors + self._sector(gb1)
            R, gamma = self.sensor_range, self.config.gamma
            r = r + self.config.shaping * (gamma * (-gd1 / R) - (-gd / R))  # (goals.shaping)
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
        self, ids: list, counts, fb, fd, n_obstacles=None, goals=None, jobs=None
    ) -> tuple[list, list, list]:
        if not ids:
            return [], [], []
        if ids != self._ids:  # (the same deciders as last tick, most ticks: the same rows array)
            rows = self.rows
            self._ids, self._rows = list(ids), np.fromiter(map(rows.__getitem__, ids), np.int64, len(ids))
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
