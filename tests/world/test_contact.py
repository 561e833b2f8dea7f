"""Contact physics (world/contact.py): nothing overlaps after a tick, the result does not depend
on the order of the carts, the grids agree with comparing every pair, head-on carts cannot
swap, walls have no gaps, the border holds."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.world.contact import SMALL_FLEET, Contact, check_step, segment_d2

R = 5.0  # the paper's carts: agent_size 10
D = 2 * R


# ---------------------------------------------------------------- a reference: every pair, dense
def ref_seg_d2(px, py, ax, ay, bx, by):
    """The module's point-to-segment formula, written again on dense matrices."""
    ux, uy = bx - ax, by - ay
    l2 = ux * ux + uy * uy
    dot = (px - ax) * ux + (py - ay) * uy
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(l2 > 0, dot / np.where(l2 > 0, l2, 1.0), 0.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    dx, dy = px - (ax + t * ux), py - (ay + t * uy)
    return dx * dx + dy * dy


def reference(world, p, e):
    """The rule of the module's docstring, every pair compared: (stands, rounds)."""
    r, a, b, rs, border, w, h = world
    n = len(p)
    moving = (e[:, 0] != p[:, 0]) | (e[:, 1] != p[:, 1])
    bad = np.zeros(n, bool)
    if len(rs):
        d2 = ref_seg_d2(e[:, :1], e[:, 1:], a[None, :, 0], a[None, :, 1], b[None, :, 0], b[None, :, 1])
        bad |= (d2 < (r + rs) * (r + rs)).any(axis=1)
    if border is not None:
        lo = border + r
        bad |= (e[:, 0] < lo) | (e[:, 0] > w - lo) | (e[:, 1] < lo) | (e[:, 1] > h - lo)
    stands = ~(moving & bad)
    rounds = 0
    while True:
        q = np.where(stands[:, None], e, p)
        dx, dy = e[:, None, 0] - q[None, :, 0], e[:, None, 1] - q[None, :, 1]
        near = dx * dx + dy * dy < (r + r) * (r + r)
        np.fill_diagonal(near, False)
        cut = moving & stands & near.any(axis=1)
        if not cut.any():
            return stands, rounds
        stands &= ~cut
        rounds += 1


def make(r=R, width=160.0, height=120.0, obstacles=(), walls=(), border=0.0):
    """(Contact, the same world for ``reference``); obstacles (x, y, r), walls (x0, y0, x1, y1, r)."""
    oxy = [(x, y) for x, y, _ in obstacles]
    wa, wb = [(w[0], w[1]) for w in walls], [(w[2], w[3]) for w in walls]
    c = Contact(r, width, height, oxy, [o[2] for o in obstacles], wa, wb, [w[4] for w in walls], border)
    a = np.array(oxy + wa, float).reshape(-1, 2)
    b = np.array(oxy + wb, float).reshape(-1, 2)
    rs = np.array([o[2] for o in obstacles] + [w[4] for w in walls], float)
    return c, (r, a, b, rs, border, width, height)


def disc_gaps(world, p):
    """The deepest overlap at positions ``p``, in px (negative: none), by square roots."""
    r, a, b, rs, border, w, h = world
    worst = -math.inf
    if len(p) > 1:
        dx, dy = p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1]
        d = np.sqrt(dx * dx + dy * dy) + np.diag(np.full(len(p), np.inf))
        worst = max(worst, float((2 * r - d).max()))
    if len(rs):
        d2 = ref_seg_d2(p[:, :1], p[:, 1:], a[None, :, 0], a[None, :, 1], b[None, :, 0], b[None, :, 1])
        worst = max(worst, float((r + rs - np.sqrt(d2)).max()))
    if border is not None:
        lo = border + r
        worst = max(
            worst, float(np.max([lo - p[:, 0], p[:, 0] - (w - lo), lo - p[:, 1], p[:, 1] - (h - lo)]))
        )
    return worst


def scatter(c, rng, n, width, height):
    """Up to ``n`` carts at free spots: batches of random spots, each kept if clear of what is
    placed and of the batch's earlier spots."""
    p = np.zeros((0, 2))
    for _ in range(30):
        xy = rng.uniform((0, 0), (width, height), (max(n, 16), 2))
        xy = xy[c.clear(xy, R, p)]
        _, later = c.overlaps(xy)
        p = np.concatenate([p, np.delete(xy, later, axis=0)])[:n]
        if len(p) == n:
            break
    return p


# ---------------------------------------------------------------- the property
@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 90),
    n_obs=st.integers(0, 12),
    n_walls=st.integers(0, 4),
    step=st.floats(0.2, 0.99),
    border=st.sampled_from([None, 0.0, 5.0]),
)
def test_random_fleets_never_overlap_and_the_order_of_carts_does_not_matter(
    seed, n, n_obs, n_walls, step, border
):
    rng = np.random.default_rng(seed)
    width, height = 160.0, 120.0
    obstacles = [(*rng.uniform((0, 0), (width, height)), rng.uniform(1, 8)) for _ in range(n_obs)]
    walls = [
        (*rng.uniform((0, 0), (width, height)), *rng.uniform((0, 0), (width, height)), rng.uniform(0.5, 5))
        for _ in range(n_walls)
    ]
    c, world = make(width=width, height=height, obstacles=obstacles, walls=walls, border=border)
    p = scatter(c, rng, n, width, height)
    assert disc_gaps(world, p) <= 1e-9
    heading = rng.uniform(0, 2 * np.pi, len(p))
    for _ in range(20):
        # half of the carts head for the middle (crowds), some stand still
        to_mid = np.arctan2(height / 2 - p[:, 1], width / 2 - p[:, 0])
        heading = np.where(rng.random(len(p)) < 0.5, to_mid, heading + rng.normal(0, 0.5, len(p)))
        s = step * D * rng.uniform(0.3, 1.0, len(p)) * (rng.random(len(p)) > 0.1)
        e = p + s[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        stands = c.settle(p, e)
        assert np.array_equal(stands, reference(world, p, e)[0])
        perm = rng.permutation(len(p))
        assert np.array_equal(c.settle(p[perm], e[perm]), stands[perm])
        p = np.where(stands[:, None], e, p)
        assert disc_gaps(world, p) <= 1e-9


def test_a_large_crowd_s_grid_agrees_with_every_pair():
    rng = np.random.default_rng(7)
    width, height = 400.0, 300.0
    obstacles = [(*rng.uniform((0, 0), (width, height)), 5.0) for _ in range(150)]
    walls = [
        (50.0, 150.0, 350.0, 150.0, 5.0),
        (200.0, 20.0, 200.0, 280.0, 3.0),
        (20.0, 20.0, 380.0, 290.0, 2.0),
    ]
    c, world = make(width=width, height=height, obstacles=obstacles, walls=walls)
    p = scatter(c, rng, 400, width, height)
    assert len(p) > 4 * SMALL_FLEET
    rounds = 0
    for _ in range(10):
        heading = rng.uniform(0, 2 * np.pi, len(p))
        e = p + 0.99 * D * np.column_stack([np.cos(heading), np.sin(heading)])
        got = c.resolve(p, e)
        stands, want_rounds = reference(world, p, e)
        assert np.array_equal(got.stands, stands) and got.rounds == want_rounds
        rounds = max(rounds, got.rounds)
        perm = rng.permutation(len(p))
        again = c.resolve(p[perm], e[perm])
        assert np.array_equal(again.stands, stands[perm]) and again.rounds == got.rounds
        edges = set(zip(got.src.tolist(), got.dst.tolist()))
        assert set(zip(perm[again.src].tolist(), perm[again.dst].tolist())) == edges
        p = got.positions(p, e)
        assert disc_gaps(world, p) <= 1e-9
    assert rounds >= 2  # the fixed point took more than one round somewhere


# ---------------------------------------------------------------- head-on, walls, the border
def corridor(step):
    """A corridor one cart wide along y = 50 between two wall capsules (touching the carts), two
    carts facing each other: ``ticks`` of each moving ``step`` towards the other."""
    walls = [(0.0, 40.0, 200.0, 40.0, 5.0), (0.0, 60.0, 200.0, 60.0, 5.0)]
    c, world = make(width=200.0, height=100.0, walls=walls)
    p = np.array([[60.0, 50.0], [140.0, 50.0]])
    v = np.array([[step, 0.0], [-step, 0.0]])
    for _ in range(int(200 / step)):
        got = c.resolve(p, p + v)
        p = got.positions(p, p + v)
        assert p[0, 0] < p[1, 0] and disc_gaps(world, p) <= 0
    return got, p


@pytest.mark.parametrize("step", [1.0, 3.0, 9.99])
def test_head_on_carts_in_a_corridor_block_each_other(step):
    got, p = corridor(step)
    assert not got.stands.any() and got.blocked.all() and not got.static.any()
    assert set(zip(got.src.tolist(), got.dst.tolist())) == {(0, 1), (1, 0)}
    assert p[1, 0] - p[0, 0] >= D and p[1, 0] - p[0, 0] < D + 2 * step  # they met, nose to nose


def test_a_step_as_long_as_a_cart_is_refused():
    check_step(9.99, R)
    for bad in (10.0, 25.0, math.nan):
        with pytest.raises(ValueError, match="diameter"):
            check_step(bad, R)
    c, _ = make()
    p = np.array([[60.0, 50.0], [80.0, 50.0]])
    with pytest.raises(ValueError, match="diameter"):
        c.settle(p, p + [[10.0, 0.0], [0.0, 0.0]])  # (it would jump onto the other cart's far side)


def test_a_cart_cannot_pass_between_two_discs_of_a_wall():
    # a wall laid as discs 20 px apart (the world's pass mode) has gaps a 10 px cart fits through;
    # the same wall as one capsule has none
    discs = [(100.0, y, 5.0) for y in range(0, 121, 20)]
    capsule = [(100.0, 0.0, 100.0, 120.0, 5.0)]
    start = np.array([[80.0, 50.0]])  # aimed at the gap between the discs at y = 40 and y = 60
    for obstacles, walls, passes in ((discs, (), True), ((), capsule, False)):
        c, world = make(width=200.0, height=120.0, obstacles=obstacles, walls=walls)
        p = start.copy()
        for _ in range(40):
            p = np.where(c.settle(p, p + [1.0, 0.0])[:, None], p + [1.0, 0.0], p)
            assert disc_gaps(world, p) <= 0
        assert (p[0, 0] > 100.0) == passes


def test_the_border_is_solid_touching_allowed_and_none_lets_carts_leave():
    c, _ = make(width=100.0, height=80.0, border=5.0)
    p = np.array([[11.0, 40.0], [50.0, 69.5], [50.0, 40.0]])
    e = p + [[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]  # to x = 10 (touching), to y = 70.5 (in the band)
    assert c.settle(p, e).tolist() == [True, False, True]
    got = c.resolve(p, e)
    assert got.static.tolist() == [False, True, False] and got.blocked.tolist() == [False, True, False]
    free, _ = make(width=100.0, height=80.0, border=None)
    assert free.settle(p, p + [[-20.0 / 3, 0.0], [0.0, 9.0], [0.0, 0.0]]).all()
    thin, _ = make(width=100.0, height=80.0, border=0.0)
    assert thin.settle(np.array([[6.0, 40.0]]), np.array([[5.0, 40.0]])).tolist() == [True]
    assert thin.settle(np.array([[6.0, 40.0]]), np.array([[4.5, 40.0]])).tolist() == [False]


# ---------------------------------------------------------------- the fixed point
def test_a_queue_moves_together_and_stops_together_behind_a_wall():
    # five carts nose to tail moving right: together they touch at E, so all move; with a wall
    # before the leader it is cancelled, and then each follower in turn (a round each)
    p = np.column_stack([20.0 + D * np.arange(5), np.full(5, 50.0)])
    e = p + [1.0, 0.0]
    c, _ = make(width=200.0, height=100.0)
    assert c.resolve(p, e).stands.all() and c.resolve(p, e).rounds == 0
    walled, _ = make(width=200.0, height=100.0, walls=[(70.5, 0.0, 70.5, 100.0, 5.0)])
    got = walled.resolve(p, e)
    assert not got.stands.any() and got.static.tolist() == [False] * 4 + [True]
    assert got.rounds == 4
    assert sorted(zip(got.src.tolist(), got.dst.tolist())) == [(0, 1), (1, 2), (2, 3), (3, 4)]


def test_still_carts_stand_and_stop_a_mover_and_two_at_one_spot_both_stay():
    c, _ = make()
    p = np.array([[50.0, 50.0], [60.5, 50.0]])
    got = c.resolve(p, p + [[1.0, 0.0], [0.0, 0.0]])
    assert got.stands.tolist() == [False, True] and got.moving.tolist() == [True, False]
    p = np.array([[50.0, 50.0], [70.0, 50.0]])  # both aim at x = 60: neither gets there
    assert c.settle(p, p + [[9.0, 0.0], [-9.0, 0.0]]).tolist() == [False, False]
    # a cancellation only grows: a cart cut for its neighbour's E stays cut when that one is cut
    p = np.array([[50.0, 50.0], [61.0, 50.0], [75.0, 50.0]])
    e = p + [[2.0, 0.0], [2.0, 0.0], [-4.0, 0.0]]
    got = c.resolve(p, e)
    assert got.stands.tolist() == [False, False, False] and got.rounds == 2


# ---------------------------------------------------------------- placement and geometry
def test_placement_questions():
    c, _ = make(obstacles=[(40.0, 40.0, 5.0)], walls=[(100.0, 30.0, 100.0, 110.0, 5.0)], border=5.0)
    p = np.array([[60.0, 60.0], [69.0, 60.0], [130.0, 60.0]])
    i, j = c.overlaps(p)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1)]
    # beside the obstacle, at the wall's rounded end, at the border
    near = np.array([[49.0, 40.0], [50.0, 40.0], [93.0, 23.0], [93.0, 22.0], [9.5, 60.0], [12.0, 60.0]])
    assert c.static_overlaps(near).tolist() == [True, False, True, False, True, False]
    spots = np.array([[60.0, 75.0], [60.0, 69.0], [45.0, 50.0], [20.0, 100.0], [8.0, 60.0], [91.0, 60.0]])
    assert c.clear(spots, R, p).tolist() == [True, False, True, True, False, False]
    assert c.clear(spots, 1.0, p).tolist() == [True, True, True, True, True, True]
    assert c.clear(spots, 20.0, p, static=False).tolist() == [False, False, False, True, True, False]
    assert c.first_overlap(60.0, 69.0, R, p) == ("cart", 0)
    assert c.first_overlap(45.0, 45.0, R) == ("obstacle", 0)
    assert c.first_overlap(95.0, 40.0, R) == ("wall", 0)
    assert c.first_overlap(8.0, 60.0, R) == ("border", -1)
    assert c.first_overlap(20.0, 100.0, R, p) is None
    assert c.carts_overlapping((64.0, 0.0), (64.0, 200.0), 1.0, p).tolist() == [0, 1]
    assert c.carts_overlapping((120.0, 60.0), (120.0, 60.0), 5.0, p).tolist() == []  # (touching)
    assert c.carts_overlapping((121.0, 60.0), (121.0, 60.0), 5.0, p).tolist() == [2]


def test_a_long_diagonal_wall_across_a_huge_world():
    # the static grid grows its cells to stay small; the wall still stops a cart anywhere along it
    side = 100_000.0
    c, _ = make(
        width=side, height=side, obstacles=[(1000.0, 5000.0, 5.0)], walls=[(0.0, 0.0, side, side, 5.0)]
    )
    assert c._shapes.count.size <= 1 << 21 and c._shapes.cell > 2 * (R + 5.0)
    t = np.array([0.001, 0.25, 0.5, 0.9])[:, None] * side
    p = np.column_stack([t[:, 0] + 10.5, t[:, 0] - 10.5])  # (15 px from the wall's line)
    e = p + [-3.0, 3.0]  # (to 10.76 px: touching it is 10 px)
    assert c.settle(p, e).tolist() == [True] * 4
    assert c.settle(p, p + [-5.0, 5.0]).tolist() == [False] * 4
    assert c.settle(np.array([[1011.0, 5000.0]]), np.array([[1009.0, 5000.0]])).tolist() == [False]


def test_segment_distance_clamps_and_a_degenerate_segment_is_its_end():
    assert segment_d2(5.0, 3.0, 0.0, 0.0, 10.0, 0.0) == 9.0
    assert segment_d2(-3.0, 4.0, 0.0, 0.0, 10.0, 0.0) == 25.0
    assert segment_d2(13.0, 4.0, 0.0, 0.0, 10.0, 0.0) == 25.0
    assert segment_d2(3.0, 4.0, 0.0, 0.0, 0.0, 0.0) == 25.0


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        Contact(0.0, 100.0, 100.0)
    with pytest.raises(ValueError, match="obstacles_r"):
        Contact(R, 100.0, 100.0, [(1.0, 2.0), (3.0, 4.0)], [1.0, 2.0, 3.0])
    c = Contact(R, 100.0, 100.0)
    with pytest.raises(ValueError, match="finite"):
        c.settle(np.array([[50.0, 50.0]]), np.array([[np.nan, 50.0]]))
    with pytest.raises(ValueError, match="one position per cart"):
        c.settle(np.zeros((2, 2)) + 50, np.zeros((3, 2)) + 50)
    assert c.settle(np.zeros((0, 2)), np.zeros((0, 2))).tolist() == []
