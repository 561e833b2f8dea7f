"""fleet.world.jams: stuck carts, the jam set and deadlocks, on hand-made ticks (issue 47, item 5)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.world.jams import Jams, groups, jam_set

#: 1 s at 10 ticks a second: stuck (deadlocked) from the 11th tick in a row on
LIMIT = 10


def counters(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(n, np.int64), np.zeros(n, np.int64)


def pairs(*p) -> tuple[np.ndarray, np.ndarray]:
    a = np.array(p, np.int64).reshape(-1, 2)
    return a[:, 0].copy(), a[:, 1].copy()


def run(jams, n, ticks, src, dst, moved=None, busy=None, state=None):
    """``ticks`` ticks of the same moves and pairs: each tick's JamTick."""
    still, jammed = state if state is not None else counters(n)
    moved = np.zeros(n, bool) if moved is None else moved
    return [jams.step(still, jammed, moved, busy, src, dst) for _ in range(ticks)]


def test_a_head_on_pair_is_one_deadlock_once_it_lasts_more_than_stuck_s():
    jams = Jams(1.0, 10.0)
    assert jams.limit == LIMIT
    src, dst = pairs((0, 1), (1, 0))
    got = run(jams, 2, 30, src, dst)
    assert all(g.new == 0 and not len(g.deadlocked) for g in got[:LIMIT])  # not before
    assert got[LIMIT].new == 1 and got[LIMIT].deadlocked.tolist() == [0, 1]
    assert sum(g.new for g in got) == 1  # counted once
    assert sum(len(g.deadlocked) for g in got) == 2 * (30 - LIMIT)  # deadlocked cart-ticks
    assert all(not len(g.stuck) for g in got)  # no task: never stuck


def test_a_queue_behind_a_leader_blocked_by_a_wall_is_stuck_but_no_deadlock():
    # cart 0 is blocked by a wall (no pair), 1 by 0, 2 by 1; all three have a task
    jams = Jams(1.0, 10.0)
    src, dst = pairs((1, 0), (2, 1))
    assert not jam_set(3, src, dst).any()
    got = run(jams, 3, 25, src, dst, busy=np.ones(3, bool))
    assert all(not len(g.stuck) for g in got[:LIMIT])
    assert all(g.stuck.tolist() == [0, 1, 2] for g in got[LIMIT:])
    assert sum(g.new for g in got) == 0 and sum(len(g.deadlocked) for g in got) == 0


def test_a_queue_behind_a_head_on_pair_belongs_to_its_deadlock():
    src, dst = pairs((0, 1), (1, 0), (2, 0), (3, 2))
    assert jam_set(5, src, dst).tolist() == [True, True, True, True, False]
    got = run(Jams(1.0, 10.0), 5, 15, src, dst)
    assert got[LIMIT].new == 1 and got[LIMIT].deadlocked.tolist() == [0, 1, 2, 3]


def test_two_pairs_are_two_deadlocks_and_a_pair_that_joins_one_later_is_none():
    jams = Jams(1.0, 10.0)
    still, jammed = counters(6)
    two = pairs((0, 1), (1, 0), (2, 3), (3, 2))
    got = run(jams, 6, 12, *two, state=(still, jammed))
    assert sum(g.new for g in got) == 2
    # carts 4 and 5 jam against cart 0's pair: their group holds carts counted before
    more = pairs((0, 1), (1, 0), (2, 3), (3, 2), (4, 0), (5, 4))
    got = run(jams, 6, 20, *more, state=(still, jammed))
    assert sum(g.new for g in got) == 0 and got[-1].deadlocked.tolist() == [0, 1, 2, 3, 4, 5]


def test_a_deadlock_that_breaks_up_and_forms_again_counts_again():
    jams = Jams(1.0, 10.0)
    state = counters(2)
    src, dst = pairs((0, 1), (1, 0))
    first = run(jams, 2, 15, src, dst, state=state)
    free = run(jams, 2, 1, *pairs(), moved=np.ones(2, bool), state=state)  # they got out
    again = run(jams, 2, 15, src, dst, state=state)
    assert sum(g.new for g in first + free + again) == 2
    assert not len(free[0].deadlocked) and state[1].tolist() == [15, 15]


def test_a_cart_s_stuck_clock_runs_only_while_it_has_a_task_and_stands():
    jams = Jams(1.0, 10.0)
    still, jammed = counters(3)
    busy = np.array([True, True, False])
    moved = np.array([False, True, False])
    got = run(jams, 3, 20, *pairs(), moved=moved, busy=busy, state=(still, jammed))
    assert still.tolist() == [20, 0, 0]  # the mover's and the idle cart's clocks stay at 0
    assert [g.stuck.tolist() for g in got[LIMIT - 1 : LIMIT + 1]] == [[], [0]]
    busy[0] = False  # its task done (or taken away): the clock starts again
    run(jams, 3, 1, *pairs(), moved=moved, busy=busy, state=(still, jammed))
    assert still.tolist() == [0, 0, 0]


def test_a_quiet_tick_clears_the_counters_then_costs_nothing():
    jams = Jams(1.0, 10.0)
    still, jammed = counters(2)
    run(jams, 2, 5, *pairs((0, 1), (1, 0)), busy=np.ones(2, bool), state=(still, jammed))
    assert still.tolist() == [5, 5] and jammed.tolist() == [5, 5]
    g = jams.step(still, jammed, np.zeros(2, bool), None)
    assert still.tolist() == [0, 0] and jammed.tolist() == [0, 0]
    assert not len(g.stuck) and not len(g.deadlocked) and g.new == 0
    still[:] = 7  # (not touched again while nothing happens: nothing was left to clear)
    jams.step(still, jammed, np.zeros(2, bool), None)
    assert still.tolist() == [7, 7]


def test_the_threshold_is_more_than_stuck_s():
    # 0.5 s at 4 ticks a second: 2 ticks; stuck from the 3rd tick in a row
    jams = Jams(0.5, 4.0)
    got = run(jams, 1, 4, *pairs(), busy=np.ones(1, bool))
    assert [len(g.stuck) for g in got] == [0, 0, 1, 1]
    with pytest.raises(ValueError):
        Jams(0.0, 125.0)
    with pytest.raises(ValueError):
        Jams(float("nan"), 125.0)


def brute_jam_set(n: int, src, dst) -> list[bool]:
    """The largest set in which every member is blocked by another member, by every subset."""
    blockers = {k: {int(d) for s, d in zip(src, dst) if s == k} for k in range(n)}
    best: set = set()
    for r in range(n + 1):
        for sub in itertools.combinations(range(n), r):
            s = set(sub)
            if all(blockers[k] & s for k in s) and len(s) > len(best):
                best = s
    return [k in best for k in range(n)]


@st.composite
def blocked_pairs(draw):
    n = draw(st.integers(1, 7))
    edges = draw(st.sets(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=12))
    edges = sorted((a, b) for a, b in edges if a != b)
    src = np.array([a for a, _ in edges], np.int64)
    dst = np.array([b for _, b in edges], np.int64)
    return n, src, dst


@settings(max_examples=200, deadline=None)
@given(blocked_pairs())
def test_the_jam_set_is_the_largest_set_of_carts_each_blocked_by_another_member(case):
    n, src, dst = case
    assert jam_set(n, src, dst).tolist() == brute_jam_set(n, src, dst)


@settings(max_examples=100, deadline=None)
@given(blocked_pairs(), st.randoms(use_true_random=False))
def test_the_figures_do_not_depend_on_the_carts_order(case, rnd):
    n, src, dst = case
    perm = list(range(n))
    rnd.shuffle(perm)
    perm = np.array(perm, np.int64)  # cart k sits in slot perm[k] of the permuted world
    order = list(range(len(src)))
    rnd.shuffle(order)  # and its pairs come in another order
    psrc, pdst = perm[src][order], perm[dst][order]
    busy = np.array([rnd.random() < 0.7 for _ in range(n)])
    moved = np.array([rnd.random() < 0.2 for _ in range(n)])
    a, b = Jams(0.5, 4.0), Jams(0.5, 4.0)
    sa, sb = counters(n), counters(n)
    pbusy, pmoved = np.zeros(n, bool), np.zeros(n, bool)
    pbusy[perm], pmoved[perm] = busy, moved
    for _ in range(5):
        ga = a.step(*sa, moved, busy, src, dst)
        gb = b.step(*sb, pmoved, pbusy, psrc, pdst)
        assert sorted(perm[ga.stuck].tolist()) == gb.stuck.tolist()
        assert sorted(perm[ga.deadlocked].tolist()) == gb.deadlocked.tolist()
        assert ga.new == gb.new
    assert (sa[0] == sb[0][perm]).all() and (sa[1] == sb[1][perm]).all()


def test_groups_are_the_connected_parts_among_members():
    members = np.array([True, True, True, False, True, True])
    src, dst = pairs((0, 1), (2, 1), (2, 3), (4, 5), (5, 4))
    assert groups(6, members, src, dst).tolist() == [0, 0, 0, -1, 4, 4]
    # a chain listed backwards still ends on its least slot
    src, dst = pairs((5, 4), (4, 3), (3, 2), (2, 1), (1, 0))
    assert groups(6, np.ones(6, bool), src, dst).tolist() == [0] * 6
