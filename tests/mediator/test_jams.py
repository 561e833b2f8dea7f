"""The mediator's logic (mediator/jams.py) and the agents' side of its advice, without Zenoh."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.agent.negotiation import Advice, AdviceBoard, advised, decide
from fleet.mediator.jams import Mediator, groups
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT


def test_groups_are_single_link_clusters():
    xy = [(0, 0), (20, 0), (40, 0), (200, 200), (215, 200), (500, 0)]
    assert groups([5, 1, 7, 3, 2, 9], xy, 25.0) == [[1, 5, 7], [2, 3], [9]]  # a chain is one group


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 300), st.floats(0, 300)), max_size=40), st.floats(5, 60))
def test_groups_equal_the_brute_force_components(xy, radius):
    ids = list(range(len(xy)))
    adj = {i: {j for j in ids if j != i and math.dist(xy[i], xy[j]) < radius} for i in ids}
    seen, brute = set(), []
    for i in ids:
        if i in seen:
            continue
        comp, todo = set(), [i]
        while todo:
            k = todo.pop()
            if k not in comp:
                comp.add(k)
                todo.extend(adj[k] - comp)
        seen |= comp
        brute.append(sorted(comp))
    assert groups(ids, xy, radius) == sorted(brute, key=lambda g: g[0])


def test_a_jam_of_stuck_agents_gets_one_agent_going_out_and_the_others_waiting():
    m = Mediator(radius=30.0, min_size=3, stuck_px=2.0, hold=25)
    ids = [4, 8, 2, 6]
    xy = [(100.0, 100.0), (120.0, 100.0), (110.0, 115.0), (400.0, 400.0)]
    heading = [90.0, 0.0, 270.0, 0.0]  # agent 8 heads east, out of the group (its centroid is west of it)
    waiting = [False, False, False, False]
    assert m.see(0, ids, xy, heading, waiting) is None  # a first look: nobody is known to be stuck yet
    a = m.see(12, ids, xy, heading, waiting)  # nobody moved: a jam
    assert a == (12, [8], [2, 4], 37, ()) and m.advised == 1 and m.told_to_wait == 2
    moved = [(x + 5.0, y) for x, y in xy]  # all moved 5 px: a group passing by, no jam
    assert m.see(24, ids, moved, heading, waiting) is None
    assert m.see(36, ids, moved, heading, [True, True, False, False]) is not None  # two of three wait: a jam


def test_a_steering_mediator_heads_every_agent_of_a_jam_straight_out_of_it():
    m = Mediator(radius=30.0, min_size=3, stuck_px=2.0, hold=25, steer=True)
    ids = [4, 8, 2, 6]
    xy = [(100.0, 100.0), (120.0, 100.0), (110.0, 120.0), (400.0, 400.0)]  # centroid (110, 106.67)
    m.see(0, ids, xy, [0.0] * 4, [False] * 4)
    a = m.see(12, ids, xy, [0.0] * 4, [False] * 4)
    assert (a.go, a.wait, a.until) == ([], [], 37) and m.told_to_wait == 0 and m.steered == 3
    head = dict(a.steer)
    assert sorted(head) == [2, 4, 8]  # the jam's agents, not the one far away
    assert head[2] == 90  # straight below the centroid (y grows down)
    assert head[4] == round(180 + math.degrees(math.atan2(6.67, 10)))  # up and to the left: 214
    assert head[8] == round(360 - math.degrees(math.atan2(6.67, 10)))  # up and to the right: 326


def test_a_steered_agent_turns_one_step_at_a_time_toward_its_heading_then_keeps_going():
    board = AdviceBoard(turn_deg=10.0)
    assert board.hear(Advice(10, (), (), 35, ((1, 90), (2, 270), (3, 181))), 11)
    east = (0.0, 0.0, 0.0)
    assert decide(KEEP_GOING, 1, 12, board, True, pose=east) == TURN_RIGHT  # 90: clockwise is nearer
    assert decide(KEEP_GOING, 2, 12, board, True, pose=east) == TURN_LEFT  # 270: anticlockwise
    assert decide(KEEP_GOING, 3, 12, board, True, pose=east) == TURN_RIGHT  # 181 rounds to 180: a tie, right
    assert decide(TURN_LEFT, 1, 12, board, True, pose=(0.0, 0.0, math.radians(90))) == KEEP_GOING  # on it
    assert board.steered == 4
    assert decide(TURN_LEFT, 1, 36, board, True, pose=east) == TURN_LEFT  # the advice has ended
    assert decide(TURN_LEFT, 9, 12, board, True, pose=east) == TURN_LEFT  # not steered
    assert decide(TURN_LEFT, 1, 12, board, True) == TURN_LEFT  # no odometry, no steering


def test_advice_whose_steering_does_not_pair_is_refused():
    from fleet.wire.errors import ProtocolError
    from fleet.wire.messages import decode, encode

    ok = encode("advice", t=1, go=[], wait=[], until=5, to=[3, 4], deg=[0, 359])
    assert decode("advice", ok)["deg"] == [0, 359]
    for bad in ({"to": [3, 4], "deg": [0]}, {"to": [3]}, {"to": [3], "deg": [360]}):
        with pytest.raises(ProtocolError):
            decode("advice", encode("advice", t=1, go=[], wait=[], until=5, **bad))


def test_the_agents_follow_advice_after_its_snapshot_until_it_ends():
    board = AdviceBoard()
    assert board.told(1, 5) is None  # no advice: as before
    assert board.hear(Advice(10, frozenset({1}), frozenset({2, 3}), 35), 11)
    assert [board.told(2, t) for t in (10, 11, 35, 36)] == [None, "wait", "wait", None]
    assert board.told(1, 20) == "go" and board.told(9, 20) is None
    board.hear(Advice(5, frozenset(), frozenset({9}), 50), 12)  # an older snapshot's advice: ignored
    assert board.told(9, 20) is None
    assert advised("wait", KEEP_GOING, True) == WAIT and advised("wait", KEEP_GOING, False) == TURN_RIGHT
    assert advised("go", KEEP_GOING, True) == KEEP_GOING and advised(None, TURN_RIGHT, True) == TURN_RIGHT


@pytest.mark.parametrize(
    "t, until, now",
    [
        (2**62, 2**62 + 25, 100),  # a forged snapshot far ahead
        (100, 2**62, 101),  # "wait until 2^62"
        (100, 99, 101),  # ends before it starts
        (100, 100 + 1251, 101),  # holds longer than MAX_ADVICE_HOLD
        (10, 35, 300),  # a snapshot too old for the agent's tick
        (10, 35, -1),  # heard before the agent's first tick
    ],
    ids=["future", "forever", "backwards", "too-long", "stale", "before-start"],
)
def test_advice_outside_the_tick_window_is_refused_and_changes_nothing(t, until, now):
    board = AdviceBoard()
    assert board.hear(Advice(90, frozenset({1}), frozenset({2}), 115), 100)
    assert not board.hear(Advice(t, frozenset(), frozenset({1, 2, 3}), until), now)
    assert board.told(2, 101) == "wait" and board.told(3, 101) is None  # the real advice still holds
    assert board.hear(Advice(102, frozenset({2}), frozenset(), 127), 103)  # and the next real one is taken
    assert board.told(2, 104) == "go"
