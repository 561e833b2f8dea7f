"""The batch learners of a learner host are bit for bit the scalar learners."""

import random

import numpy as np
import pytest

from fleet.agent.learner import SarsaLearner, agent_rng
from fleet.host.batch import BatchLearners, supports
from fleet.rules.lookahead import Motion
from fleet.wire.learner_config import LearnerConfig


def random_scan(rng: random.Random):
    n = rng.choice([0, 0, 1, 2, 5, 12])
    b = [rng.choice([0.0, 45.0, 90.0, 135.0, 359.99999999999994, rng.uniform(0, 360)]) for _ in range(n)]
    d = [
        rng.choice([0.0, 0.0, 1.0, 9.999, 10.0, 19.5, 99.99, 100.0, 150.0, rng.uniform(0, 120)])
        for _ in range(n)
    ]
    if n >= 2 and rng.random() < 0.3:
        d[1] = d[0]  # a tie for the nearest: the first one wins
    return b, d


@pytest.mark.parametrize(
    "approach,wait,exploration,ties",
    [
        ("angle-distance", True, 0.038, "keep-going"),
        ("angle-distance", False, 0.3, "keep-going"),
        ("cardinal", True, 0.038, "keep-going"),
        ("cardinal", False, 0.5, "keep-going"),
        ("angle-distance", True, 1.0, "keep-going"),
        ("angle-distance", True, 0.038, "turn-left"),
        ("cardinal", False, 0.1, "turn-left"),
    ],
)
def test_batch_equals_scalar_learners(approach, wait, exploration, ties):
    cfg = LearnerConfig(
        approach=approach, wait_enabled=wait, exploration=exploration, alpha=0.7, gamma=0.8, ties=ties
    )
    motion = Motion(1.0, 10.0)
    n = 9
    scalar = [SarsaLearner(cfg, motion, agent_rng(5, i)) for i in range(n)]
    batch = BatchLearners(cfg, motion, [agent_rng(5, i) for i in range(n)])
    rng = random.Random(7)
    rows, arr = [], None
    for _ in range(400):
        if not rows or rng.random() < 0.7:
            rows = sorted(rng.sample(range(n), rng.randint(1, n)))  # who decides this tick
            arr = np.array(rows)
        # (else the same deciders, in the same array: what it looked up for them is reused)
        scans = [random_scan(rng) for _ in rows]
        want = [scalar[i].step(b, d) for i, (b, d) in zip(rows, scans)]
        counts = np.array([len(b) for b, _ in scans], dtype=np.int64)
        fb = np.array([x for b, _ in scans for x in b], dtype=float)
        fd = np.array([x for _, d in scans for x in d], dtype=float)
        acts, rewards, states = batch.step(arr, counts, fb, fd)
        assert acts == [w.action for w in want]
        assert rewards == [w.reward for w in want]
        assert states == [w.state for w in want]
    for i in range(n):
        t = batch.qtable(i)
        assert t.q == scalar[i].q.q and t.visits == scalar[i].q.visits
        assert batch.digest_and_coverage(i) == (scalar[i].q.digest(), scalar[i].q.coverage())
        assert batch.steps[i] == scalar[i].steps


def test_geometric_cardinal_is_left_to_the_scalar_learners():
    assert not supports(LearnerConfig(approach="cardinal", lookahead="geometric"))
    assert supports(LearnerConfig(approach="cardinal")) and supports(LearnerConfig())


@pytest.mark.parametrize(
    "approach,exploration,shaping,delivery",
    [
        ("angle-distance", 0.038, 1.0, 0.0),
        ("cardinal", 0.2, 1.0, 0.0),
        ("cardinal", 0.038, 10.0, 100.0),
        ("angle-distance", 0.5, 0.0, 50.0),
    ],
)
def test_batch_goal_directed_learners_equal_the_scalar_ones(approach, exploration, shaping, delivery):
    # a scenario's carts on a learner host: states x 8 goal sectors, the goal moved by the
    # look-ahead, the shaping and the delivery reward, bit for bit the scalar learners
    cfg = LearnerConfig(
        approach=approach,
        exploration=exploration,
        alpha=0.7,
        gamma=0.8,
        goal=True,
        shaping=shaping,
        delivery=delivery,
    )
    assert supports(cfg)
    motion = Motion(1.0, 10.0)
    n = 7
    scalar = [SarsaLearner(cfg, motion, agent_rng(3, i)) for i in range(n)]
    batch = BatchLearners(cfg, motion, [agent_rng(3, i) for i in range(n)])
    rng = random.Random(11)
    jobs = [0] * n
    delivered = 0
    for _ in range(500):
        rows = sorted(rng.sample(range(n), rng.randint(1, n)))
        arr = np.array(rows)
        scans = [random_scan(rng) for _ in rows]
        goals = [
            [
                rng.choice([0.0, 22.5, 67.49999999999999, 337.5, 359.99999999999994, rng.uniform(0, 360)]),
                rng.choice([0.0, 3.0, rng.uniform(0, 400)]),
            ]
            for _ in rows
        ]
        for i in rows:  # tasks that go idle -> to a pickup -> loaded -> idle (a delivery)
            if rng.random() < 0.3:
                delivered += jobs[i] == 2
                jobs[i] = (jobs[i] + 1) % 3
        tasks = [jobs[i] for i in rows]
        want = [
            scalar[i].step(b, d, None, goal=g, job=j) for i, (b, d), g, j in zip(rows, scans, goals, tasks)
        ]
        counts = np.array([len(b) for b, _ in scans], dtype=np.int64)
        fb = np.array([x for b, _ in scans for x in b], dtype=float)
        fd = np.array([x for _, d in scans for x in d], dtype=float)
        acts, rewards, states = batch.step(arr, counts, fb, fd, goals, tasks)
        assert acts == [w.action for w in want]
        assert rewards == [w.reward for w in want]
        assert states == [w.state for w in want]
    assert delivered > 20
    for i in range(n):
        t = batch.qtable(i)
        assert t.n_states == scalar[i].q.n_states and t.q == scalar[i].q.q and t.visits == scalar[i].q.visits


def test_nearest_objects_keep_each_scan_s_first_minimum_as_min_does():
    # ties on purpose (a few distances only), empty scans, and minima at or beyond the range
    from fleet.rules.angle_distance import nearest_array as nearest_objects

    rng = np.random.default_rng(0)
    for _ in range(200):
        counts = rng.integers(0, 6, int(rng.integers(1, 40)))
        fd = rng.choice([5.0, 7.0, 50.0, 100.0, 120.0], int(counts.sum()))
        fb = rng.uniform(0, 360, len(fd))
        angle, dist, seen = nearest_objects(counts, fb, fd, 100.0)
        at = 0
        for j, c in enumerate(counts.tolist()):
            scan = list(zip(fd[at : at + c].tolist(), fb[at : at + c].tolist()))
            at += c
            d, b = min(scan, key=lambda e: e[0]) if scan else (100.0, 0.0)  # (min keeps the first)
            expect = (b, d, True) if d < 100.0 else (0.0, 100.0, False)
            assert (angle[j], dist[j], seen[j]) == expect
