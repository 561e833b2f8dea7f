"""Bags and carts (fleet.world.tasks): arrivals at the stations' rates, the award to the
nearest idle cart, pick-up and drop, a cart that goes, and the figures."""

import pytest

from fleet.wire.scenario import parse_scenario
from fleet.world.tasks import IDLE, LOADED, TO_PICKUP, Dispatch


def scenario(rate=3600.0, weights=None):
    pick = {"name": "in", "role": "pickup", "at": [50, 50], "rate": rate, "radius": 10}
    if weights:
        pick["to"] = weights
    return parse_scenario({"world": {"size": [400, 300]}, "depot": {"at": [200, 150]},
                           "stations": [pick, {"name": "a", "role": "dropoff", "at": [350, 50], "radius": 10},
                                        {"name": "b", "role": "dropoff", "at": [350, 250], "radius": 10}]}, "t.toml")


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


def test_a_bag_goes_to_the_nearest_idle_cart_and_ties_to_the_lower_id():
    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1, 2, 3])
    d.bags.append(__import__("fleet.world.tasks", fromlist=["Bag"]).Bag(0, "in", "a", 0))
    d.queue["in"].append(0)
    ev = d.step(1, {1: (150.0, 50.0), 2: (50.0, 150.0), 3: (300.0, 300.0)})  # 1 and 2 both 100 px away
    assert ev.awarded == [(0, 1)] and d.task == {1: TO_PICKUP, 2: IDLE, 3: IDLE}
    assert d.goal(1) == "in" and d.goal(2) == "depot"


def test_a_cart_loads_at_its_pickup_and_delivers_at_the_dropoff():
    from fleet.world.tasks import Bag

    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[7])
    d.bags.append(Bag(0, "in", "b", 3))
    d.queue["in"].append(0)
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
    assert f["utilisation"] == pytest.approx(3 / 4)  # busy in ticks 5, 6 and 7 of the 4 it was seen


def test_a_cart_that_goes_gives_its_bag_back_once_and_another_takes_it():
    from fleet.world.tasks import Bag

    d = Dispatch(scenario(rate=0.0), 10.0, 1, carts=[1])
    d.bags.append(Bag(0, "in", "a", 0))
    d.queue["in"].append(0)
    d.step(1, {1: (55.0, 55.0)})  # awarded (the award comes after the stations' checks)
    d.step(2, {1: (55.0, 55.0)})  # loaded
    assert d.task[1] == LOADED
    d.drop_cart(1)
    assert d.waiting() == 1 and d.bags[0].loaded is None and d.bags[0].reassigned == 1
    d.add_cart(2)
    ev = d.step(3, {2: (300.0, 100.0)})
    assert ev.awarded == [(0, 2)] and d.figures(10, 10.0)["reassigned"] == 1
