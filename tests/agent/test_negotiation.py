"""Negotiation's rule, cells and bus (agent/negotiation.py), without Zenoh."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.agent.negotiation import (
    Intent,
    IntentBook,
    NegotiationBus,
    Negotiator,
    cell_of,
    cells_touching,
    listen_cells,
    near,
    next_position,
    rank,
    reach,
)
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT

EAST = 0.0  # heading 0 rad: +x


def coming(aid, x, y, dx):
    """An intent of agent ``aid`` at (x, y) moving by dx along x."""
    return Intent(aid, 0, x, y, x + dx, y)


def test_an_agent_gives_way_to_a_lower_id_in_its_path_and_only_then():
    me = Negotiator(5, speed=1.0, turn_deg=10.0, radius=20.0)
    pose = (100.0, 100.0, EAST)
    ahead = [coming(2, 115.0, 100.0, -1.0)]  # 15 px ahead, coming towards me: expected at 113
    assert me.decide(pose, KEEP_GOING, ahead) == WAIT and me.yields == 1
    assert me.decide(pose, KEEP_GOING, [coming(7, 115.0, 100.0, -1.0)]) == KEEP_GOING  # a higher id gives way
    assert me.decide(pose, KEEP_GOING, [coming(2, 160.0, 100.0, -1.0)]) == KEEP_GOING  # far away
    behind = [coming(2, 90.0, 100.0, -1.0)]  # behind me, going away: my step takes me away from it
    assert me.decide(pose, KEEP_GOING, behind) == KEEP_GOING
    assert me.decide(pose, WAIT, ahead) == WAIT  # standing still already
    keep_right = Negotiator(5, 1.0, 10.0, 20.0, wait_enabled=False)  # no Wait: keep right
    assert keep_right.decide(pose, KEEP_GOING, ahead) == TURN_RIGHT
    assert keep_right.decide(pose, TURN_RIGHT, ahead) == TURN_RIGHT
    it = me.intent(9, pose, TURN_LEFT)
    assert (it.id, it.t, it.x, it.y) == (5, 9, 100.0, 100.0)
    assert (it.nx, it.ny) == next_position(100.0, 100.0, EAST, TURN_LEFT, 1.0, 10.0)
    assert it.ny < 100.0  # a left turn heads to -y (bearings clockwise, y down), as the world's step does


def test_yielding_by_turning_turns_away_from_the_neighbour_s_path_and_keeps_moving():
    me = Negotiator(5, 1.0, 10.0, 20.0, yield_by="turn")
    pose = (100.0, 100.0, EAST)
    # ahead and a little to the left (-y is left: bearings clockwise, y down): turn right
    assert me.decide(pose, KEEP_GOING, [coming(2, 114.0, 97.0, -1.0)]) == TURN_RIGHT and me.yields == 1
    # ahead and a little to the right: turn left
    assert me.decide(pose, KEEP_GOING, [coming(2, 114.0, 103.0, -1.0)]) == TURN_LEFT and me.yields == 2
    # already turning away: nothing to give way to, and no yield counted
    assert me.decide(pose, TURN_LEFT, [coming(2, 114.0, 103.0, -1.0)]) == TURN_LEFT and me.yields == 2
    # dead ahead: a tie, keep right; it does so with Wait disabled too
    assert me.decide(pose, KEEP_GOING, [coming(2, 114.0, 100.0, -1.0)]) == TURN_RIGHT
    no_wait = Negotiator(5, 1.0, 10.0, 20.0, wait_enabled=False, yield_by="turn")
    assert no_wait.decide(pose, KEEP_GOING, [coming(2, 114.0, 103.0, -1.0)]) == TURN_LEFT
    assert me.decide(pose, KEEP_GOING, [coming(7, 114.0, 97.0, -1.0)]) == KEEP_GOING  # a higher id gives way


def test_a_rotating_priority_is_a_strict_order_each_period_and_everyone_goes_first_sometimes():
    a, b = (
        Negotiator(3, 1.0, 10.0, priority="rotating", rotate_ticks=50),
        Negotiator(8, 1.0, 10.0, priority="rotating", rotate_ticks=50),
    )
    firsts = {3: 0, 8: 0}
    for t in range(0, 50 * 200, 50):
        assert a.outranks(8, t) != b.outranks(3, t)  # exactly one of them goes first
        assert a.outranks(8, t) == a.outranks(8, t + 49)  # the same rank through a period
        firsts[8 if a.outranks(8, t) else 3] += 1
    assert min(firsts.values()) > 60  # 200 periods: each goes first often
    assert rank(3, 7) == rank(3, 7) and rank(3, 7) != rank(3, 8) and 0 <= rank(3, 7) < 2**64
    assert Negotiator(3, 1.0, 10.0).outranks(2, 0) and not Negotiator(3, 1.0, 10.0).outranks(8, 0)  # by id


def test_next_position_is_the_world_s_step():
    from fleet.wire.world_config import WorldConfig
    from fleet.world.sim import World

    w = World(WorldConfig(n_agents=4, n_obstacles=0, border=False, seed=2))
    s = w.sense()
    acts = dict(zip(s.ids, (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT)))
    before = {
        aid: (float(w.pos[k, 0]), float(w.pos[k, 1]), float(w.heading[k])) for k, aid in enumerate(w.ids)
    }
    w.step(acts)
    for k, aid in enumerate(w.ids):
        x, y, h = before[aid]
        assert next_position(x, y, h, acts[aid], 1.0, 10.0) == (float(w.pos[k, 0]), float(w.pos[k, 1]))


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0, 2 * math.pi),
    st.sampled_from([KEEP_GOING, TURN_LEFT, TURN_RIGHT]),
    st.lists(
        st.tuples(
            st.integers(0, 9),
            st.floats(-60, 60),
            st.floats(-60, 60),
            st.floats(0, 2 * math.pi),
            st.booleans(),
        ),
        max_size=12,
    ),
)
def test_intents_beyond_reach_never_matter(h, action, others):
    """The rule's geometry: only neighbours within ``reach`` can make an agent give way, so the
    intents it hears beyond them (which depend on Zenoh's timing) never change its decision,
    whichever the yield and the priority."""
    pose = (0.0, 0.0, h)
    intents = [
        Intent(i, 0, x, y, x + (math.cos(hh) if moving else 0.0), y + (math.sin(hh) if moving else 0.0))
        for i, x, y, hh, moving in others
    ]
    for rule in (
        {},
        {"yield_by": "turn"},
        {"priority": "rotating"},
        {"yield_by": "turn", "priority": "rotating"},
    ):
        assert Negotiator(10, 1.0, 10.0, 20.0, **rule).decide(pose, action, intents) == Negotiator(
            10, 1.0, 10.0, 20.0, **rule
        ).decide(pose, action, near(intents, pose, 20.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-500, 500),
    st.floats(-500, 500),
    st.floats(0, 2 * math.pi),
    st.floats(0, 2 * math.pi),
    st.floats(0, 2 * math.pi),
)
def test_the_cells_listened_to_cover_every_neighbour_that_can_matter_next_tick(x, y, h0, h1, angle):
    """Listening after a decision at (x, y) -> next, an agent covers the disc of ``reach``
    around wherever its next step takes it from ``next``: the neighbours it reads there."""
    size, radius, speed = 100.0, 20.0, 1.0
    nxt = (x + math.cos(h0), y + math.sin(h0))
    cells = listen_cells((x, y, h0), nxt, radius, speed, size)
    after = (nxt[0] + math.cos(h1), nxt[1] + math.sin(h1))  # where it decides the tick after next
    px = after[0] + reach(radius, speed) * math.cos(angle) * 0.999
    py = after[1] + reach(radius, speed) * math.sin(angle) * 0.999
    assert cell_of(px, py, size) in cells
    # and the cells still kept while the next tick's intents arrive cover the disc around next
    assert (
        cell_of(
            nxt[0] + reach(radius, speed) * math.cos(angle) * 0.999,
            nxt[1] + reach(radius, speed) * math.sin(angle) * 0.999,
            size,
        )
        in cells
    )


def test_cells_touching_and_the_book():
    assert cells_touching(150.0, 150.0, 10.0, 100.0) == {(1, 1)}
    assert cells_touching(100.0, 150.0, 10.0, 100.0) == {(0, 1), (1, 1)}
    assert cell_of(-0.5, 99.9, 100.0) == (-1, 0)
    book = IntentBook()
    book.now = 3
    for t in (3, 4, 4, 5):
        book.add(Intent(t, t, 0.0, 0.0, 1.0, 0.0))
    book.add(Intent(4, 4, 9.0, 0.0, 9.0, 0.0))  # the same agent's intent for a tick, again: the last one
    assert sorted(i.id for i in book.of(4)) == [4] and book.of(4)[0].x == 9.0
    assert 3 not in book.by_tick and 5 in book.by_tick  # older ones forgotten, newer ones kept


def test_the_bus_hears_nothing_until_an_agent_s_cells_stood_for_a_tick():
    bus = NegotiationBus(1.0, 10.0, 20.0, 100.0)
    # agent 0 at (100, 50) heading east; agent 1 at (115, 50) heading west: face to face
    p0, p1 = [100.0, 50.0, 0.0], [115.0, 50.0, math.pi]
    applied = [bus.tick(t, [0, 1], [p0, p1], [KEEP_GOING, KEEP_GOING], [False, False]) for t in range(3)]
    assert applied[0] == applied[1] == [KEEP_GOING, KEEP_GOING]  # first two decisions: nothing heard yet
    assert applied[2] == [KEEP_GOING, WAIT]  # then agent 1 gives way to agent 0
    assert bus.sent == 6 and bus.yields == 1 and bus.heard > 0
    # a respawn: nothing heard at that decision and the next (it had not listened where it is)
    assert bus.tick(3, [0, 1], [p0, p1], [KEEP_GOING, KEEP_GOING], [False, True]) == [KEEP_GOING, KEEP_GOING]
    assert bus.tick(4, [0, 1], [p0, p1], [KEEP_GOING, KEEP_GOING], [False, False]) == [KEEP_GOING, KEEP_GOING]
    assert bus.tick(5, [0, 1], [p0, p1], [KEEP_GOING, KEEP_GOING], [False, False]) == [KEEP_GOING, WAIT]
    # a tick without the other's intent (it waits: it does not decide) gives nothing to yield to
    assert bus.tick(6, [1], [p1], [KEEP_GOING], [False]) == [WAIT]  # agent 0's intent of tick 5
    assert bus.tick(7, [1], [p1], [KEEP_GOING], [False]) == [KEEP_GOING]


def test_the_book_keeps_only_a_window_of_ticks_and_a_bounded_number_each():
    from fleet.agent.negotiation import PER_TICK

    book = IntentBook(ahead=13)
    book.now = 100
    assert not book.add(Intent(1, 2**40, 0.0, 0.0, 1.0, 0.0))  # far ahead: refused
    assert not book.add(Intent(1, 98, 0.0, 0.0, 1.0, 0.0))  # older than the tick it is read at
    assert book.add(Intent(1, 99, 0.0, 0.0, 1.0, 0.0)) and book.add(Intent(1, 113, 0.0, 0.0, 1.0, 0.0))
    assert not book.add(Intent(1, 114, 0.0, 0.0, 1.0, 0.0))
    kept = sum(book.add(Intent(i, 105, 0.0, 0.0, 1.0, 0.0)) for i in range(3 * PER_TICK))
    assert kept == PER_TICK and len(book.by_tick[105]) == PER_TICK
    assert book.add(Intent(7, 105, 5.0, 0.0, 1.0, 0.0))  # an id already there: replaced, not refused
    assert sum(len(v) for v in book.by_tick.values()) <= 15 * PER_TICK


def test_predicted_obstacles_are_where_the_rule_expects_each_neighbour_as_a_scan_sees_it():
    from fleet.agent.negotiation import predicted

    pose = (100.0, 100.0, math.radians(90))  # heading down (+y): 9 turn steps of 10 degrees
    heard = [coming(2, 100.0, 120.0, 0.0)._replace(ny=119.0)]  # 20 px ahead, coming up 1 px a tick
    ((b, d),) = predicted(heard, pose, 10.0)
    assert d == 18.0 and b == 0.0  # expected at 118: straight ahead, 18 px
    ((b, d),) = predicted([coming(3, 110.0, 100.0, 0.0)], pose, 10.0)
    assert d == 10.0 and b == pytest.approx(270.0)  # standing to my left (+x when heading +y)
    assert predicted([], pose, 10.0) == []


def test_a_learner_s_look_ahead_counts_predicted_obstacles_its_state_does_not():
    from fleet.agent.learner import build_learner
    from fleet.wire.learner_config import LearnerConfig

    world = {"speed": 1.0, "turn_deg": 10.0, "seed": 3, "sensor_range": 100.0}
    for approach in ("angle-distance", "cardinal"):
        cfg = LearnerConfig(approach=approach, negotiate=True, intents_ahead=True, exploration=0.0)
        a, b = build_learner(world, cfg, 0), build_learner(world, cfg, 0)
        da = a.step([180.0], [60.0])  # something behind, far
        db = b.step([180.0], [60.0], predicted=[[0.0, 11.0]])  # and a neighbour expected 11 px ahead
        assert da.state == db.state and da.action == db.action  # the state is the scan's alone
        assert db.reward < da.reward  # the look-ahead saw it coming
        assert b.step([180.0], [60.0], predicted=[]) == a.step(
            [180.0], [60.0]
        )  # nothing predicted: as before


def test_hearing_first_then_ticking_is_the_bus_s_own_tick():
    def run(split: bool):
        bus = NegotiationBus(1.0, 10.0)
        out = []
        poses = [(100.0 + k, 100.0, 0.0) for k in range(3)]
        for t in range(6):
            ids, acts, moved = [0, 1, 2], [KEEP_GOING] * 3, [False] * 3
            heard = bus.hear(t, ids, poses, moved) if split else None
            out.append(bus.tick(t, ids, poses, acts, moved, None, heard))
        return out, bus.yields

    assert run(True) == run(False) and run(True)[1] > 0
