"""The route graph of a scenario (fleet.baggage.lanes): lanes that join the depot to every
station, clear of the walls, shortest routes, and a grid where a scenario gives no lanes."""

import math

import pytest

from fleet.baggage.lanes import Lanes, segment_distance
from fleet.wire.errors import ConfigError
from fleet.wire.scenario import SHIPPED, load_scenario, parse_scenario
from fleet.world.sim import World


def base(**over):
    d = {
        "world": {"size": [400, 300], "obstacles": 0},
        "depot": {"at": [60, 150]},
        "stations": [
            {"name": "in", "role": "pickup", "at": [40, 40], "rate": 60},
            {"name": "out", "role": "dropoff", "at": [350, 250]},
        ],
    }
    d.update(over)
    return d


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_joins_the_depot_to_every_station(name):
    sc = load_scenario(name)
    lanes = Lanes(sc)
    for s in sc.stations:
        route = lanes.route("depot", s.name)
        assert route[0] == "depot" and route[-1] == s.name
        walked = sum(math.dist(lanes.nodes[a], lanes.nodes[b]) for a, b in zip(route, route[1:]))
        assert walked == pytest.approx(lanes.length("depot", s.name))
    for p in sc.pickups:  # and every pickup to every dropoff it sends bags to
        for d, _ in p.weights:
            assert lanes.length(p.name, d) >= math.dist((p.x, p.y), (sc.station(d).x, sc.station(d).y)) - 1e-9


def test_no_lane_of_a_shipped_scenario_comes_closer_to_a_wall_than_the_clearance():
    for name in SHIPPED:
        sc = load_scenario(name)
        lanes = Lanes(sc)
        for a, nbrs in lanes.adj.items():
            for b, _ in nbrs:
                seg = (*lanes.nodes[a], *lanes.nodes[b])
                assert all(segment_distance(seg, w) >= 10.0 for w in sc.walls), (name, a, b)


def test_a_wall_across_the_world_cuts_a_station_off():
    sc = parse_scenario(base(walls=[{"from": [200, 0], "to": [200, 300]}]), "cut.toml")
    with pytest.raises(ConfigError, match="cut.toml: lanes: no lane joins station 'out' to the depot"):
        Lanes(sc)


def test_a_given_lane_through_a_wall_is_refused():
    d = base(
        walls=[{"from": [200, 0], "to": [200, 200]}], lanes={"edges": [["depot", "in"], ["depot", "out"]]}
    )
    with pytest.raises(ConfigError, match="the lane depot-out runs into a wall"):
        Lanes(parse_scenario(d, "x.toml"))


def test_given_lanes_route_along_them_and_the_grid_goes_round_a_wall():
    d = base(
        walls=[{"from": [200, 0], "to": [200, 200]}],
        lanes={"waypoints": {"gap": [200, 250]}, "edges": [["in", "depot", "gap", "out"]]},
    )
    lanes = Lanes(parse_scenario(d, "x.toml"))
    assert not lanes.grid and lanes.route("in", "out") == ["in", "depot", "gap", "out"]
    grid = Lanes(parse_scenario(base(walls=[{"from": [200, 0], "to": [200, 200]}]), "x.toml"))
    assert grid.grid
    route = grid.route("in", "out")
    assert any(grid.nodes[n][1] > 200 for n in route)  # under the wall's end, not through it
    straight = math.dist((40, 40), (350, 250))
    assert straight < grid.length("in", "out") < 2 * straight


def test_segment_distance_crossing_touching_and_apart():
    assert segment_distance((0, 0, 10, 10), (0, 10, 10, 0)) == 0.0
    assert segment_distance((0, 0, 10, 0), (0, 3, 10, 3)) == 3.0
    assert segment_distance((0, 0, 10, 0), (13, 4, 20, 4)) == 5.0


def test_the_world_lays_a_scenarios_walls_as_fixed_obstacles():
    sc = load_scenario("hall")
    w = World(sc.world_config(n_agents=4, seed=1))
    plain = World(sc.world_config(n_agents=4, seed=1).replace(walls=()))
    assert len(w.obs_xy) - len(plain.obs_xy) == len(sc.wall_points())
    assert (
        int((~w.obs_border).sum()) == sc.obstacles == 0
    )  # walls count with the border, not as random obstacles


def test_the_nearest_node_is_one_the_point_sees_not_one_behind_a_wall():
    d = base(
        walls=[{"from": [200, 0], "to": [200, 200]}],
        lanes={
            "waypoints": {"west": [190, 100], "east": [215, 100], "gap": [200, 250]},
            "edges": [["in", "west", "depot", "gap", "out"], ["east", "out"]],
        },
    )
    lanes = Lanes(parse_scenario(d, "x.toml"))
    assert lanes.nearest(211, 100) == "east" and lanes.nearest(185, 100) == "west"
    assert lanes.nearest(220, 10) == "east"


def test_the_guide_walks_a_cart_along_its_route_and_reroutes_a_stuck_one():
    from fleet.baggage.lanes import Guide

    d = base(
        walls=[{"from": [200, 0], "to": [200, 200]}],
        lanes={"waypoints": {"gap": [200, 250]}, "edges": [["in", "depot", "gap", "out"]]},
    )
    g = Guide(Lanes(parse_scenario(d, "x.toml")), reach=15.0, patience=100)
    assert g.waypoint(1, 40.0, 45.0, "out", 0) == (60.0, 150.0)  # by "in": next, the depot
    assert g.waypoint(1, 58.0, 148.0, "out", 10) == (200.0, 250.0)  # at the depot: next, the gap
    assert g.waypoint(1, 120.0, 200.0, "out", 50) == (200.0, 250.0)
    assert (
        g.waypoint(1, 120.0, 200.0, "out", 200) == (200.0, 250.0) and g.reroutes == 1
    )  # stuck: routed again
    assert g.waypoint(1, 200.0, 250.0, "out", 201) == (350.0, 250.0)
    assert g.waypoint(1, 350.0, 250.0, "out", 202) == (350.0, 250.0)  # the goal itself stays the last
    assert g.waypoint(1, 350.0, 250.0, "in", 203) == (200.0, 250.0)  # a new goal: a new route


def test_carts_start_round_the_depot_and_never_behind_a_wall():
    import numpy as np

    sc = load_scenario("hall")
    for n in (8, 150):  # 150: the square reaches into the islands, whose insides no cart may start in
        cfg = sc.world_config(n_agents=n, seed=2)
        w = World(cfg)
        x, y, _ = sc.depot
        assert len(w.ids) == n and np.abs(w.pos - [x, y]).max() <= cfg.depot_reach()
        in_island = (
            (w.pos[:, 0] > 450)
            & (w.pos[:, 0] < 950)
            & (((w.pos[:, 1] > 150) & (w.pos[:, 1] < 300)) | ((w.pos[:, 1] > 500) & (w.pos[:, 1] < 650)))
        )
        assert not in_island.any()
    assert (
        World(sc.world_config(n_agents=8, seed=2)).digest_bytes()
        == World(sc.world_config(n_agents=8, seed=2)).digest_bytes()
    )
