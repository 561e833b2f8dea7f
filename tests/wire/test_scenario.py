"""Scenario files (docs/formats.md, "Scenario files"): the shipped ones load, every field is
checked, and a bad file is refused with one line naming the file and the field."""

import math

import pytest

from fleet.wire.errors import ConfigError
from fleet.wire.scenario import (
    SHIPPED,
    Scenario,
    load_scenario,
    parse_scenario,
    point_segment_distance,
    wall_points,
)
from fleet.wire.world_config import WorldConfig

GOOD = """
name = "tiny"
[world]
size = [400, 300]
obstacles = 5
[depot]
at = [60, 150]
[[walls]]
from = [200, 0]
to = [200, 200]
[[stations]]
name = "in"
role = "pickup"
at = [40, 40]
rate = 60
to = { out = 1 }
[[stations]]
name = "out"
role = "dropoff"
at = [350, 250]
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_shipped_scenarios_load_by_name_and_have_pickups_dropoffs_and_walls_where_promised():
    got = {n: load_scenario(n) for n in SHIPPED}
    assert {n: (len(s.pickups), len(s.dropoffs)) for n, s in got.items()} == {
        "open": (4, 4),
        "hall": (6, 8),
        "pier": (3, 6),
    }
    assert got["open"].obstacles == 250 and (got["open"].width, got["open"].height) == (1184.0, 761.0)
    assert got["hall"].walls and got["hall"].edges and got["pier"].walls and not got["pier"].edges


def test_a_good_file_gives_its_fields(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert (sc.name, sc.width, sc.height, sc.obstacles, sc.border) == ("tiny", 400.0, 300.0, 5, True)
    assert sc.walls == ((200.0, 0.0, 200.0, 200.0),) and sc.depot == (60.0, 150.0, 40.0)
    assert sc.station("in").weights == (("out", 1.0),) and sc.station("in").rate == 60.0
    assert Scenario.from_dict(sc.to_dict()) == sc  # (what a run's config carries)


def test_a_pickup_without_weights_sends_its_bags_to_every_dropoff_alike(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD.replace("to = { out = 1 }\n", "")))
    assert sc.station("in").weights == (("out", 1.0),)


def test_rectangles_are_their_four_sides_and_walls_are_discs_at_most_the_spacing_apart(tmp_path):
    sc = load_scenario(
        write(tmp_path, GOOD.replace("from = [200, 0]\nto = [200, 200]", "rect = [200, 10, 50, 100]"))
    )
    assert len(sc.walls) == 4
    pts = wall_points(sc.walls, sc.spacing)
    assert len(pts) == len(set(pts))  # each corner once
    assert (200.0, 10.0) in pts and (250.0, 110.0) in pts
    # every point of every wall lies within half a spacing of a disc's centre
    for x0, y0, x1, y1 in sc.walls:
        for k in range(101):
            x, y = x0 + (x1 - x0) * k / 100, y0 + (y1 - y0) * k / 100
            assert min(math.dist((x, y), p) for p in pts) <= sc.spacing / 2 + 1e-9


@pytest.mark.parametrize(
    "edit, words",
    [
        (
            ('[[stations]]\nname = "out"', '[[stations]]\nname = "in"'),
            "stations[1].name: 'in' is given to two stations",
        ),
        (("to = { out = 1 }", "to = { gate = 1 }"), "stations[0].to: 'gate' is not a dropoff station"),
        (('role = "dropoff"', 'role = "pickup"\nrate = 1'), "no dropoff station"),
        (('role = "pickup"', 'role = "belt"'), "stations[0].role: must be one of pickup, dropoff"),
        (("rate = 60", "rate = -1"), "stations[0].rate: must be a finite number in [0, 3600]"),
        (("rate = 60", "rate = nan"), "stations[0].rate: must be a finite number"),
        (("rate = 60", ""), "stations[0].rate: missing"),
        (("size = [400, 300]", "size = [400, inf]"), "world.size: must be 2 finite numbers"),
        (("obstacles = 5", 'obstacles = 5\ncolour = "red"'), "world.colour: unknown field"),
        (('name = "tiny"', 'name = "tiny"\nversion = 2'), "version: unknown field"),
        (("at = [40, 40]", "at = [200, 100]"), "station 'in' at (200, 100) is inside a wall"),
        (("at = [40, 40]", "at = [500, 40]"), "station 'in' at (500, 40) is outside the 400x300 world"),
        (("[depot]\nat = [60, 150]", "[depot]\nat = [201, 150]"), "the depot at (201, 150) is inside a wall"),
        (("[depot]\nat = [60, 150]", ""), "depot: missing"),
        (("to = [200, 200]", "to = [200, 900]"), "a wall leaves the 400x300 world"),
        (("from = [200, 0]", "from = [200, 200]"), "walls[0]: from and to are the same point"),
        (("to = { out = 1 }", "to = { out = 0 }"), "every weight is 0"),
        (('name = "tiny"', 'name = "tiny"\ncarts = 0'), "carts: must be an integer in [1, 100000]"),
        (
            ("obstacles = 5", 'obstacles = 5\ncontact = "soft"'),
            "world.contact: must be one of 'pass', 'block'",
        ),
        (("obstacles = 5", "obstacles = 5\nborder = false"), 'world.contact = "block" (the default) needs'),
        (
            ('role = "dropoff"', 'role = "dropoff"\nrate = 5'),
            "stations[1].rate: only a pickup station has one",
        ),
    ],
)
def test_a_bad_field_is_refused_in_one_line_naming_the_file_and_the_field(tmp_path, edit, words):
    old, new = edit
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: ") and words in msg and "\n" not in msg, msg


def test_the_learning_ladder_s_lanes_load_by_name_one_cart_400_px_apart():
    from fleet.wire.scenario import LADDER

    got = {n: load_scenario(n) for n in LADDER}
    for sc in got.values():
        (a,), (b,) = sc.pickups, sc.dropoffs
        assert sc.carts == 1 and abs(b.x - a.x) == 400.0 and a.y == b.y and not sc.walls
    assert (got["lane"].obstacles, got["lane-obstacles"].obstacles) == (0, 100)


def test_a_scenario_names_its_own_fleet(tmp_path):
    assert {n: load_scenario(n).carts for n in SHIPPED} == {"open": 4, "hall": 8, "pier": 4}
    assert load_scenario(write(tmp_path, GOOD)).carts == 8  # (none given: DEFAULT_CARTS)
    assert load_scenario(write(tmp_path, "carts = 3\n" + GOOD, "c.toml")).carts == 3


def test_a_scenario_s_carts_are_solid_unless_its_file_says_pass(tmp_path):
    """Issue 47: ``block`` whenever a scenario is given, the file's ``contact`` key, and the
    paper's world (no scenario) stays ``pass``."""
    assert {load_scenario(n).world_fields()["contact"] for n in SHIPPED} == {"block"}
    assert load_scenario(write(tmp_path, GOOD)).world_config(n_agents=2).contact == "block"
    loose = GOOD.replace("obstacles = 5", 'obstacles = 5\ncontact = "pass"\nborder = false')
    sc = load_scenario(write(tmp_path, loose, "loose.toml"))
    assert (sc.contact, sc.world_fields()["contact"], sc.border) == ("pass", "pass", False)
    # the scenario's JSON a world config carries is the same under either (its contact is the config's)
    solid = load_scenario(write(tmp_path, GOOD))
    passing = load_scenario(
        write(tmp_path, GOOD.replace("obstacles = 5", 'obstacles = 5\ncontact = "pass"'), "p.toml")
    )
    assert (solid.contact, passing.contact) == ("block", "pass") and solid.to_json() == passing.to_json()
    assert WorldConfig().contact == "pass"


@pytest.mark.parametrize("text, words", [("[world\n", "not valid TOML"), ("", "world: missing")])
def test_a_file_that_is_not_a_scenario_is_refused(tmp_path, text, words):
    with pytest.raises(ConfigError, match=words):
        load_scenario(write(tmp_path, text))


def test_a_missing_file_a_fifo_and_a_huge_file_are_refused(tmp_path):
    import os

    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "none.toml")
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ConfigError, match="not a regular file"):
        load_scenario(tmp_path / "fifo")
    big = write(tmp_path, "#" * (2 << 20))
    with pytest.raises(ConfigError, match="larger than"):
        load_scenario(big)


def test_lanes_must_name_known_places_and_come_with_edges(tmp_path):
    with pytest.raises(ConfigError, match=r"lanes.edges\[0\]: 'nowhere' is no waypoint"):
        parse_scenario({**_data(), "lanes": {"edges": [["in", "nowhere"]]}}, "x.toml")
    with pytest.raises(ConfigError, match="waypoints but no edges"):
        parse_scenario({**_data(), "lanes": {"waypoints": {"a": [10, 10]}}}, "x.toml")
    with pytest.raises(ConfigError, match="lanes.waypoints.in: a station or the depot has that name"):
        parse_scenario(
            {**_data(), "lanes": {"waypoints": {"in": [10, 10]}, "edges": [["in", "out"]]}}, "x.toml"
        )


def _data():
    from fleet.wire.toml import tomllib

    return tomllib.loads(GOOD)


def test_world_config_lays_walls_inside_the_world_only():
    with pytest.raises(ConfigError, match="leaves the"):
        WorldConfig(walls=((0.0, 0.0, 5000.0, 0.0),))
    with pytest.raises(ConfigError, match="4 finite numbers"):
        WorldConfig(walls=((0.0, 0.0, float("nan"), 0.0),))
    with pytest.raises(
        ConfigError, match="more than a world holds"
    ):  # 10,000 walls of 100,000 px, 1 px apart
        WorldConfig(
            width=100_000.0,
            height=100_000.0,
            border_spacing=1.0,
            walls=((0.0, 0.0, 100_000.0, 0.0),) * 10_000,
        )
    w = WorldConfig(walls=[[1, 2, 3, 4]])  # (a message's lists become tuples)
    assert w.walls == ((1.0, 2.0, 3.0, 4.0),) and WorldConfig.from_dict(w.to_dict()) == w


def test_point_segment_distance():
    assert point_segment_distance(0, 5, -10, 0, 10, 0) == 5.0
    assert point_segment_distance(13, 4, -10, 0, 10, 0) == 5.0
    assert point_segment_distance(3, 4, 0, 0, 0, 0) == 5.0


def test_a_depot_is_checked_and_gives_the_fleet_room():
    with pytest.raises(ConfigError, match="depot must be"):
        WorldConfig(depot=(1.0, 2.0))
    with pytest.raises(ConfigError, match="outside the"):
        WorldConfig(depot=(5000.0, 2.0, 40.0))
    w = WorldConfig(depot=[100, 100, 40], n_agents=4)
    assert w.depot == (100.0, 100.0, 40.0) and w.depot_reach() == 40.0
    assert WorldConfig(depot=(100, 100, 40), n_agents=200).depot_reach() == pytest.approx(
        200.0
    )  # sqrt(400) * 10


@pytest.mark.parametrize("cfg", [WorldConfig(), WorldConfig(walls=((1, 2, 3, 4),), depot=(10, 20, 30))])
def test_a_world_config_survives_a_message_with_or_without_walls_and_depot(cfg):
    import msgpack

    got = WorldConfig.from_dict(
        msgpack.unpackb(msgpack.packb(cfg.to_dict()))
    )  # (empty tuples come back as lists)
    assert got == cfg and got.depot == cfg.depot and got.walls == cfg.walls
