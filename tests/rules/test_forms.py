"""Each rule's forms agree bit for bit (fleet.rules): the scalar form (the lean agent's), the
array form (numpy: the world's scan, the batch learners, fleet.env) and the compiled form (its
loops run as plain Python, and compiled by numba where the fast extra is installed), fed the
same inputs: edge cases, hypothesis' draws and large random batches."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fleet.rules import angle_distance, cardinal, compiled, geometry, goal, lookahead
from fleet.rules.angle_distance import AngleDistanceEncoder
from fleet.rules.cardinal import CardinalEncoder, Partitions
from fleet.rules.lookahead import Motion
from fleet.wire.actions import ACTIONS, WAIT

needs_numba = pytest.mark.skipif(
    not compiled.AVAILABLE, reason="numba is not installed (pip install 'fleet[fast]')"
)

M = Motion(1.0, 10.0)
TURN, V = (np.array([m[i] for m in lookahead.moves(M)]) for i in range(2))


def bits(a) -> bytes:
    return np.asarray(a, dtype=np.float64).tobytes()


# --------------------------------------------------------------------------- the sensor's geometry
def bearing_cases() -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(7)
    edges = [
        (0.0, 0.0, 10.0),
        (-0.0, 0.0, 0.0),
        (0.0, -0.0, 359.0),
        (0.0, 5.0, 0.0),
        (-3.0, 0.0, 359.0),
        (1e-300, -1e-300, 180.0),
        (2.0, 2.0, 45.0),
        (-2.0, 2.0, 0.0),
        (5e-324, 0.0, 90.0),
        (3.0, -3.0, 315.0),
    ]
    rows = np.column_stack(
        [rng.normal(0, 50, 100_000), rng.normal(0, 50, 100_000), rng.integers(0, 360, 100_000) * 1.0]
    )
    return edges + [tuple(v) for v in rows.tolist()]


def loop_bearings(f, cases) -> list[float]:
    dx, dy, h = (np.array(c) for c in zip(*cases))
    m = len(cases)
    f(dx, dy, h, m, geometry.atan_array(), np.empty(m), np.empty(m))
    # (written in place)
    return dx.tolist()


def test_a_bearing_s_three_forms_are_one_rule():
    cases = bearing_cases()
    want = [geometry.bearing_deg(*c) for c in cases]
    dx, dy, h = (np.array(c) for c in zip(*cases))
    assert bits(geometry.bearings(dx, dy, h)) == bits(want)
    assert bits(loop_bearings(geometry.bearings_loop, cases)) == bits(want)
    # in [0, 360), never -0.0
    assert all(0.0 <= b < 360.0 and math.copysign(1.0, b) == 1.0 for b in want)


@needs_numba
def test_the_compiled_bearings_four_at_a_time_are_the_scalar_rule():
    # compiled without the division's check, its loops run on four entries at once (SIMD): every
    # bit the scalar rule's, the odd entries after the last group of four too
    cases = bearing_cases()[:20_003]
    got = loop_bearings(geometry.compiled_bearings(), cases)
    assert bits(got) == bits([geometry.bearing_deg(*c) for c in cases])


finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(finite, finite, st.integers(0, 35).map(lambda k: k * 10.0)), min_size=1, max_size=20)
)
def test_a_bearing_s_forms_agree_on_any_offset(cases):
    dx, dy, h = (np.array(c, dtype=np.float64) for c in zip(*cases))
    want = [geometry.bearing_deg(*c) for c in cases]
    assert bits(geometry.bearings(dx, dy, h)) == bits(want)
    assert bits(loop_bearings(geometry.bearings_loop, cases)) == bits(want)
    assert [geometry.reading(*c)[0] for c in cases] == want


_EDGES = [0.0, -0.0, 5e-324, -5e-324, -1e-300, 1e-300, 3.0, -3.0, 1e-17, -1e-17, 100.0, -100.0, 1e300, -1e300]


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(-200.0, 200.0), st.sampled_from(_EDGES)),
            st.one_of(st.floats(-200.0, 200.0), st.sampled_from(_EDGES)),
            st.integers(0, 35),
            st.sampled_from([10.0, 1.0, 0.1, 120.0]),
        ),
        min_size=1,
        max_size=40,
    )
)
@example(
    [(1e300, -1e-300, 0, 10.0), (5.0, -5e-324, 0, 1.0), (-3.0, 1e-17, 18, 10.0)]
)  # -0.0, and 360.0 - tiny
def test_a_scan_s_bearings_are_atan2_less_the_heading_wrapped_as_numpy_s_remainder(rows):
    # geometry.bearings (both scans') against the long way: atan2_deg, the heading taken
    # away, ``% 360.0`` (numpy's remainder: -0.0 made +0.0, a tiny negative rounded up to
    # 360.0, then made 0.0) and 0.0 on the object's centre; the same bits, and the values of
    # the scalar bearing_deg (the goals' and the negotiation's)
    dx, dy = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    h = np.array([(r[2] * round(360.0 / r[3]) // 36) * r[3] for r in rows])  # on each turn step's lattice
    want = np.remainder(geometry._array_math().atan2_deg(dy, dx) - h, 360.0)
    want[want >= 360.0] = 0.0
    want[(dx == 0.0) & (dy == 0.0)] = 0.0
    got = geometry.bearings(dx.copy(), dy.copy(), h)
    assert got.tobytes() == want.tobytes()
    assert got.tolist() == [
        geometry.bearing_deg(a, b, c) for a, b, c in zip(dx.tolist(), dy.tolist(), h.tolist())
    ]
    assert ((got >= 0.0) & (got < 360.0)).all()


# --------------------------------------------------------------------------- the look-ahead
points = st.tuples(st.floats(0.0, 359.99), st.floats(0.0, 200.0), st.sampled_from(ACTIONS))


@settings(max_examples=200, deadline=None)
@given(st.lists(points, min_size=1, max_size=30))
def test_the_look_ahead_s_forms_agree(pts):
    b, d, a = (np.array(c) for c in zip(*pts))
    a = a.astype(np.int64)
    got_b, got_d = lookahead.relative_array(b, d, TURN[a], V[a])
    want = [lookahead.relative(bb, dd, *lookahead.move_of(int(aa), M)) for bb, dd, aa in pts]
    assert bits(got_b) == bits([w[0] for w in want]) and bits(got_d) == bits([w[1] for w in want])


# --------------------------------------------------------------------------- flat scans
def flat_scans(seed: int, n_scans: int = 3_000, sensor_range: float = 60.0):
    """Random flat scans with the rules' edges: empty scans, ties of the nearest, bearings on the
    partitions' edges and an ulp either side, distances about Algorithm 2's thresholds and the
    range."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 12, n_scans)
    counts[:50] = 0
    n = int(counts.sum())
    fb = rng.uniform(0.0, 360.0, n)
    edges = [0.0, 45.0, 135.0, 225.0, 315.0, 359.99999999999994, 44.99999999999999, 315.00000000000006]
    edges += [134.99999999999997, 225.00000000000003, 270.0, 90.0, 180.0, 5e-324]
    fb[: len(edges) * 20] = np.tile(edges, 20)
    fd = rng.uniform(0.0, 80.0, n)
    fd[rng.random(n) < 0.2] = 25.0
    near = rng.random(n) < 0.05
    fd[near] = rng.choice(
        [10.0, 20.0, sensor_range, 9.999999999999998, 19.999999999999996, 59.99999999999999], int(near.sum())
    )
    bounds = np.zeros(n_scans + 1, np.int64)
    counts.cumsum(out=bounds[1:])
    scans = [(fb[lo:hi].tolist(), fd[lo:hi].tolist()) for lo, hi in zip(bounds[:-1], bounds[1:])]
    return counts, fb, fd, bounds, scans


@pytest.mark.parametrize("seed", [0, 1])
def test_the_angle_distance_approach_s_forms_are_one_rule(seed):
    R = 60.0
    counts, fb, fd, bounds, scans = flat_scans(seed, sensor_range=R)
    enc = AngleDistanceEncoder(R)
    n = len(counts)
    acts = np.random.default_rng(seed).integers(0, 4, n)
    scalar = [enc.transition(b, d, int(a), M) for (b, d), a in zip(scans, acts.tolist())]
    # the observation (Wait: predicted unchanged, the reward of the observed distance)
    waits = [enc.transition(b, d, WAIT, M) for b, d in scans]
    angle, dist, seen = angle_distance.nearest_array(counts, fb, fd, R)
    assert seen.tolist() == (dist < R).tolist()
    states = angle_distance.states_array(angle, dist, 25, 20, R).tolist()
    rewards = angle_distance.rewards_array(dist)
    assert states == [t[0] for t in scalar] == [t[0] for t in waits] == [t[1] for t in waits]
    assert bits(rewards) == bits([t[2] for t in waits])
    # the look-ahead of each scan's action
    a1, d1 = angle_distance.lookahead_array(angle, dist, seen, acts, TURN, V, R)
    assert angle_distance.states_array(a1, d1, 25, 20, R).tolist() == [t[1] for t in scalar]
    assert bits(angle_distance.rewards_array(d1)) == bits([t[2] for t in scalar])
    # the compiled pass: the states and rewards of the observations
    got_s, got_r = np.empty(n, np.int64), np.empty(n)
    angle_distance.states_rewards_loop(fb, fd, bounds, R, 25, 20, got_s, got_r)
    assert got_s.tolist() == states and bits(got_r) == bits(rewards)


def test_algorithm_2_and_3_are_the_same_in_every_form_at_their_edges():
    d = [0.0, 5.0, 9.999999999999998, 10.0, 15.0, 19.999999999999996, 20.0, 57.3, 100.0, -1.0]
    ad = AngleDistanceEncoder()
    want = [ad.transition([0.0], [v], WAIT, M)[2] if v < 100.0 else 100.0 for v in d]
    assert angle_distance.rewards_array(np.array(d)).tolist() == want
    assert [ad.transition([0.0], [v], WAIT, M)[2] for v in (9.9, 10.0, 19.9, 20.0, 42.0)] == [
        -10.0,
        10.0,
        10.0,
        20.0,
        42.0,
    ]
    n = [0, 1, 2, 7, 40]
    front = [CardinalEncoder().reward(Partitions((k, 0, 0, 0))) for k in n]
    assert cardinal.rewards_array(np.array(n)).tolist() == front == [5.0, -1.0, -2.0, -7.0, -40.0]


@settings(max_examples=300, deadline=None)
@given(st.floats(-1e12, 1e12), st.floats(-1e12, 1e12))
def test_an_angle_distance_state_is_the_same_index_in_both_forms_for_any_finite_reading(a, d):
    # the array form clamps before it truncates (a forged scan's huge value cannot overflow the cast)
    scalar = AngleDistanceEncoder(100.0).transition([a], [d], WAIT, M)
    want = (0.0, 100.0) if not d < 100.0 else (a, d)
    assert angle_distance.states_array(np.array([want[0]]), np.array([want[1]]), 25, 20, 100.0).tolist() == [
        scalar[0]
    ]


@pytest.mark.parametrize("seed", [0, 1])
def test_the_cardinal_approach_s_forms_are_one_rule(seed):
    counts, fb, fd, bounds, scans = flat_scans(seed)
    enc = CardinalEncoder()
    obs = [enc.observe(b, d) for b, d in scans]
    c = cardinal.partition_counts(counts, fb)
    assert [tuple(r) for r in c.tolist()] == [o.counts for o in obs]
    states = [enc.state(o) for o in obs]
    assert cardinal.states_array(c).tolist() == states
    rewards = [enc.reward(o) for o in obs]
    assert bits(cardinal.rewards_array(c[:, 0])) == bits(rewards)
    n = len(counts)
    got_s, got_r = np.empty(n, np.int64), np.empty(n)
    cardinal.states_rewards_loop(fb, bounds, got_s, got_r)
    assert got_s.tolist() == states and bits(got_r) == bits(rewards)
    # Fig. 5: the paper's look-ahead, one action per scan
    acts = np.random.default_rng(seed).integers(0, 4, n)
    rotated = cardinal.rotated_array(c, acts)
    want = [enc.lookahead(Partitions(o.counts), int(a), M).counts for o, a in zip(obs, acts.tolist())]
    assert [tuple(r) for r in rotated.tolist()] == want


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(0.0, 359.99999999999994), max_size=40))
def test_a_partition_is_the_same_in_both_forms(bs):
    c = cardinal.partition_counts(np.array([len(bs)]), np.array(bs, dtype=np.float64))
    assert tuple(c[0].tolist()) == CardinalEncoder().observe(bs, [1.0] * len(bs)).counts


@needs_numba
@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_the_compiled_states_and_rewards_are_the_numpy_forms_to_the_bit(approach):
    counts, fb, fd, bounds, _ = flat_scans(2)
    got, want = [], []
    for on, out in ((True, got), (False, want)):
        was = compiled.use(on)
        try:
            if approach == "cardinal":
                out.extend(cardinal.states_and_rewards(bounds, fb))
            else:
                out.extend(angle_distance.states_and_rewards(bounds, fb, fd, 60.0))
        finally:
            compiled.use(was)
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# --------------------------------------------------------------------------- the goal
goals = st.tuples(st.floats(0.0, 359.99999999999994), st.floats(0.0, 2000.0), st.sampled_from(ACTIONS))


@settings(max_examples=200, deadline=None)
@given(st.lists(goals, min_size=1, max_size=30), st.sampled_from([4, 8, 16]), st.floats(0.1, 0.99))
def test_the_goal_s_forms_agree(gs, sectors, gamma):
    gb, gd, a = (np.array(c) for c in zip(*gs))
    a = a.astype(np.int64)
    assert goal.sectors_array(gb, sectors).tolist() == [goal.goal_sector(b, sectors) for b in gb.tolist()]
    gb1, gd1 = goal.goals_after_array(gb, gd, a, TURN, V)
    want = [goal.goal_after(b, d, int(x), M) for b, d, x in gs]
    assert bits(gb1) == bits([w[0] for w in want]) and bits(gd1) == bits([w[1] for w in want])
    assert bits(goal.shaping_array(gd, gd1, gamma, 100.0)) == bits(
        [goal.shaping(d0, d1, gamma, 100.0) for d0, d1 in zip(gd.tolist(), gd1.tolist())]
    )
    # Wait: where it is
    assert all(w == (b, d) for w, (b, d, x) in zip(want, gs) if x == WAIT)
