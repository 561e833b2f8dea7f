"""Ghost carts (fleet.baggage.ghosts): the free-flow limit, on the routes, checked against the
limit worked out on paper from the routes' lengths, the speed and the arrival rates."""

import pytest

from fleet.baggage.ghosts import GhostFleet, free_flow_per_hour, free_flow_rate
from fleet.baggage.lanes import Lanes
from fleet.wire.scenario import load_scenario, parse_scenario


def line(rate):
    """One pickup and one dropoff 300 px apart on a straight lane through the depot."""
    return parse_scenario(
        {
            "world": {"size": [400, 200]},
            "depot": {"at": [200, 100]},
            "stations": [
                {"name": "in", "role": "pickup", "at": [50, 100], "rate": rate},
                {"name": "out", "role": "dropoff", "at": [350, 100]},
            ],
            "lanes": {"edges": [["in", "depot", "out"]]},
        },
        "line.toml",
    )


def test_the_limit_on_paper_of_a_straight_line():
    sc = line(3600.0)
    f = free_flow_rate(sc)
    assert f["loaded_px"] == f["empty_px"] == 270.0 and f["arrivals"] == 3600.0  # 300 px less two 15 px radii
    # 2 carts at 1 px a tick and 10 ticks a second: a 540 px cycle is 54 s, so 133.3 bags an hour
    assert free_flow_per_hour(sc, 2, 1.0, 10.0) == pytest.approx(7200 / 54)
    assert free_flow_per_hour(line(30.0), 50, 1.0, 10.0) == 30.0  # never more than arrive


@pytest.mark.parametrize("carts", [1, 3])
def test_saturated_ghosts_deliver_the_limit_on_paper_within_5_percent(carts):
    sc = line(3600.0)  # a bag a second: always one waiting
    g = GhostFleet(sc, carts, speed=2.0, tick_rate=10.0, seed=1)
    g.run(3600.0)  # an hour (36,000 ticks of 10 a second)
    hours = 1.0
    got = g.dispatch.figures(g.tick, 10.0)["delivered"] / hours
    want = free_flow_per_hour(sc, carts, 2.0, 10.0)
    assert abs(got / want - 1) < 0.05, (got, want)


def test_unsaturated_ghosts_deliver_what_arrives():
    sc = line(360.0)  # a bag every 10 s; 4 carts, a 30 s cycle: far from saturated
    g = GhostFleet(sc, 4, speed=2.0, tick_rate=10.0, seed=2)
    f = g.run(3600.0)
    assert f["bags"] == pytest.approx(360, rel=0.15)  # Poisson: sd about 19
    assert f["delivered"] >= f["bags"] - 4 and f["waiting"] <= 4
    assert f["delivery_s"]["p50"] < 40 and f["utilisation"] < 0.9


def test_ghosts_in_the_shipped_hall_follow_its_lanes_and_deliver():
    from fleet.wire.scenario import load_scenario

    sc = load_scenario("hall")
    lanes = Lanes(sc)
    g = GhostFleet(sc, 8, speed=1.0, tick_rate=125.0, seed=3, lanes=lanes)
    f = g.run(300.0)
    assert f["delivered"] > 0 and f["reassigned"] == 0
    assert g.guide.reroutes == 0  # nothing stands in a ghost's way


def test_the_fleet_s_rate_on_paper_is_the_limit_without_the_arrivals_cap():
    sc = load_scenario("hall")
    capped, fleet = (free_flow_per_hour(sc, 16, 1.0, 125.0, saturated=s) for s in (False, True))
    assert capped == 720.0 and fleet > capped  # 16 carts could carry more than the hall's 720 bags an hour
    assert free_flow_per_hour(sc, 2, 1.0, 125.0) == free_flow_per_hour(sc, 2, 1.0, 125.0, saturated=True)
