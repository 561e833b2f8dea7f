"""Bags and carts (fleet.baggage.tasks): arrivals at the stations' rates, the contract net (calls,
answers, the award to the nearest answer) and the mediator's award, pick-up and drop, a cart
that goes, and the figures."""

import pytest

from fleet.baggage.tasks import IDLE, LOADED, TO_PICKUP, Dispatch
from fleet.wire.bids import answers, assign, nearest_call
from fleet.wire.scenario import parse_scenario


def scenario(rate=3600.0, weights=None):
    pick = {"name": "in", "role": "pickup", "at": [50, 50], "rate": rate, "radius": 10}
    if weights:
        pick["to"] = weights
    return parse_scenario(
        {
            "world": {"size": [400, 300]},
            "depot": {"at": [200, 150]},
            "stations": [
                pick,
                {"name": "a", "role": "dropoff", "at": [350, 50], "radius": 10},
                {"name": "b", "role": "dropoff", "at": [350, 250], "radius": 10},
            ],
        },
        "t.toml",
    )


def test_arrivals_follow_the_rate_and_the_weights():
    d = Dispatch(scenario(rate=3600.0, weights={"a": 3, "b": 1}), tick_rate=10.0, seed=1)
    for t in range(20_000):  # p = 0.1 a tick
        d.step(t, {})
    n = len(d.bags)
    assert 1800 < n < 2200  # 2,000 expected; sd about 42
    share_a = sum(b.dropoff == "a" for b in d.bags) / n
    assert 0.72 < share_a < 0.78
    assert d.waiting() == n and all(b.arrived >= 0 for b in d.bags)


def test_same_seed_same_bags_other_seed_other():
    def bags(seed):
        d = Dispatch(scenario(rate=360.0), 10.0, seed)
        for t in range(3000):
            d.step(t, {})
        return [(b.arrived, b.dropoff) for b in d.bags]

    assert bags(4) == bags(4) and bags(4) != bags(5)


def one_bag(d, dropoff="a", arrived=0):
    from fleet.baggage.tasks import Bag

    d.bags.append(Bag(len(d.bags), "in", dropoff, arrived))
    d.queue["in"].append(d.bags[-1].id)


def answer(d, tick, positions):
    """The idle carts' answers to ``d``'s calls, as fleet.wire.bids has each cart compute it."""
    ids = sorted(positions)
    for aid, k, bag, dist in answers(d.calls, ids, [positions[c] for c in ids], [d.task[c] for c in ids]):
        assert d.hear(tick, aid, k, bag, dist)


def test_the_station_calls_its_bag_and_gives_it_to_the_nearest_answer_ties_to_the_lower_id():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2, 3])
    one_bag(d)
    at = {1: (150.0, 50.0), 2: (50.0, 150.0), 3: (300.0, 300.0)}  # 1 and 2 both 100 px away
    ev = d.step(0, at)
    assert (
        ev.awarded == [] and d.calls == [(0, 0, 50.0, 50.0)] and d.call_tick == 1
    )  # called, nobody answered yet
    answer(d, 1, at)
    assert d.heard == {0: (10000.0, 1)} and d.answers == 3
    ev = d.step(1, at)
    assert ev.awarded == [(0, 1)] and d.task == {1: TO_PICKUP, 2: IDLE, 3: IDLE}
    assert d.goal(1) == "in" and d.goal(2) == "depot" and d.calls == []


def test_answers_that_do_not_fit_an_open_call_are_refused_and_counted():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2])
    one_bag(d)
    d.step(0, {1: (60.0, 50.0), 2: (70.0, 50.0)})
    assert not d.hear(0, 1, 0, 0, 1.0)  # another tick's
    assert not d.hear(1, 1, 0, 5, 1.0)  # a bag nobody called
    assert not d.hear(1, 1, 3, 0, 1.0)  # another station's
    assert not d.hear(1, 9, 0, 0, 1.0)  # no such cart
    assert not d.hear(1, 1, 0, 0, float("nan"))
    assert d.refused == 5 and d.answers == 0
    assert d.hear(1, 2, 0, 0, 400.0)  # (a cart's word: it says how far it is)
    ev = d.step(1, {1: (60.0, 50.0), 2: (70.0, 50.0)})
    assert ev.awarded == [(0, 2)]  # only 2 answered
    assert not d.hear(2, 2, 0, 0, 1.0)  # loaded carts do not bid; nothing is called
    f = d.figures(10, 10.0)
    assert f["answers"] == 1 and f["refused_answers"] == 6


def test_a_station_awards_one_bag_a_tick_and_each_cart_answers_the_nearest_call():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2])
    one_bag(d, "a", 0)
    one_bag(d, "b", 1)
    at = {1: (60.0, 50.0), 2: (70.0, 50.0)}
    d.step(0, at)
    assert [c[1] for c in d.calls] == [0]  # the oldest bag first
    answer(d, 1, at)
    assert d.step(1, at).awarded == [(0, 1)] and [c[1] for c in d.calls] == [1]
    answer(d, 2, at)
    assert d.step(2, at).awarded == [(1, 2)]


def test_the_mediator_gives_every_waiting_bag_to_the_nearest_idle_cart_on_the_board_of_the_tick_before():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2, 3], allocation="mediator")
    one_bag(d)
    one_bag(d, "b")
    at = {1: (150.0, 50.0), 2: (50.0, 150.0), 3: (300.0, 300.0)}  # 1 and 2 both 100 px away
    assert d.step(0, at).awarded == []  # posted: the oldest bags (as many as idle carts), every idle cart
    assert d.board == (
        [(0, 50.0, 50.0), (1, 50.0, 50.0)],
        [(1, 150.0, 50.0), (2, 50.0, 150.0), (3, 300.0, 300.0)],
    )
    assert d.board_tick == 1 and d.calls == []  # (no calls: nobody answers)
    assert assign(*d.board) == [(0, 1), (1, 2)]  # oldest first, the lower id of equals
    d.answer_here(1, [], [], [])  # the mediator in process: the same rule
    ev = d.step(1, at)
    assert ev.awarded == [(0, 1), (1, 2)] and d.task == {1: TO_PICKUP, 2: TO_PICKUP, 3: IDLE}
    assert d.figures(10, 10.0)["assignments"] == 2 and d.board == ([], [(3, 300.0, 300.0)])
    with pytest.raises(ValueError, match="allocation must be one of nearest, mediator"):
        Dispatch(scenario(rate=0.0), 10.0, 1, allocation="auction")


def test_an_assignment_that_no_longer_fits_is_refused_and_counted():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2], allocation="mediator")
    one_bag(d)
    at = {1: (150.0, 50.0), 2: (50.0, 150.0)}
    d.step(0, at)
    assert not d.hear_assign(5, [(0, 1)])  # another tick's board
    # bag 0 twice, a cart that is gone, a bag that is not there, a cart that is not idle after its bag
    assert d.hear_assign(1, [(0, 1), (0, 2), (7, 1)])
    d.drop_cart(2)
    ev = d.step(1, {1: at[1]})
    assert ev.awarded == [(0, 1)]
    f = d.figures(10, 10.0)
    assert f["assignments"] == 1 and f["refused_assignments"] == 1 + 2


def test_the_mediators_board_survives_a_checkpoint():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2], allocation="mediator")
    one_bag(d)
    d.step(0, {1: (150.0, 50.0), 2: (50.0, 150.0)})
    e = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2], allocation="mediator")
    e.restore(d.to_state())
    assert (e.board, e.board_tick) == (d.board, d.board_tick) and e.board[0] == [(0, 50.0, 50.0)]
    bad = d.to_state()
    bad["board"][0] = [[9, 0.0, 0.0]]
    with pytest.raises(ValueError, match="bags on the board"):
        e.restore(bad)


def test_a_cart_loads_at_its_pickup_and_delivers_at_the_dropoff():
    from fleet.baggage.tasks import Bag

    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[7])
    d.bags.append(Bag(0, "in", "b", 3))
    d.queue["in"].append(0)
    d.step(4, {7: (200.0, 150.0)})
    answer(d, 5, {7: (200.0, 150.0)})
    d.step(5, {7: (200.0, 150.0)})
    assert d.task[7] == TO_PICKUP
    d.step(6, {7: (345.0, 245.0)})  # at the dropoff before its bag is loaded: nothing
    assert d.task[7] == TO_PICKUP
    ev = d.step(7, {7: (55.0, 55.0)})
    assert ev.loaded == [0] and d.task[7] == LOADED and d.goal(7) == "b"
    ev = d.step(9, {7: (345.0, 245.0)})
    assert ev.delivered == [0] and d.task[7] == IDLE and d.goal(7) == "depot"
    f = d.figures(ticks=3600, tick_rate=10.0)  # 6 minutes
    assert f["delivered"] == 1 and f["per_hour"] == 10.0 and f["delivery_s"] == {"p50": 0.6, "p95": 0.6}
    assert f["waiting"] == 0 and f["reassigned"] == 0
    assert f["utilisation"] == pytest.approx(3 / 5)  # busy in ticks 5, 6 and 7 of the 5 it was seen


def test_a_cart_that_goes_gives_its_bag_back_once_and_another_takes_it():
    from fleet.baggage.tasks import Bag

    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1])
    d.bags.append(Bag(0, "in", "a", 0))
    d.queue["in"].append(0)
    d.step(0, {1: (55.0, 55.0)})  # called
    answer(d, 1, {1: (55.0, 55.0)})
    d.step(1, {1: (55.0, 55.0)})  # awarded (the award comes after the stations' checks)
    d.step(2, {1: (55.0, 55.0)})  # loaded
    assert d.task[1] == LOADED
    d.drop_cart(1)
    assert d.waiting() == 1 and d.bags[0].loaded is None and d.bags[0].reassigned == 1
    d.add_cart(2)
    d.step(3, {2: (300.0, 100.0)})  # called again
    answer(d, 4, {2: (300.0, 100.0)})
    ev = d.step(4, {2: (300.0, 100.0)})
    assert ev.awarded == [(0, 2)] and d.figures(10, 10.0)["reassigned"] == 1


def test_a_cart_answers_the_call_nearest_it_first_of_equals():
    calls = [(0, 7, 0.0, 0.0), (2, 9, 20.0, 0.0), (3, 4, -20.0, 0.0)]
    assert nearest_call(15.0, 0.0, calls) == (2, 9, 25.0)
    assert nearest_call(0.0, 0.0, calls) == (0, 7, 0.0)
    assert nearest_call(-10.0, 0.0, calls[1:]) == (3, 4, 100.0)  # 30 px against 10
    assert nearest_call(10.0, 0.0, calls) == (0, 7, 100.0)  # equal to station 2's: the first
    assert nearest_call(1.0, 1.0, []) is None
    assert answers(calls, [5, 6], [(15.0, 0.0, 0.0), (0.0, 0.0, 0.0)], [0, 1]) == [
        (5, 2, 9, 25.0)
    ]  # 6 is busy
