"""A scenario's bags in the world (baggage/cargo.py): goal readings, deliveries, the digest and
checkpoints, a cart that leaves mid-task; a world without stations is as before."""

import math

import msgpack
import pytest

from fleet.agent.reactive import ReactiveController
from fleet.rules.geometry import bearing_deg as relative_bearing
from fleet.rules.goal import goal_after
from fleet.rules.lookahead import Motion
from fleet.wire.scenario import load_scenario
from fleet.wire.world_config import WorldConfig
from fleet.world.sim import World


def scenario_world(name="open", n_agents=2, obstacles=0, seed=1) -> World:
    sc = load_scenario(name)
    return World(
        WorldConfig(
            width=sc.width,
            height=sc.height,
            n_obstacles=obstacles,
            border=sc.border,
            border_spacing=sc.spacing,
            walls=sc.walls,
            depot=sc.depot,
            scenario=sc.to_json(),
            n_agents=n_agents,
            seed=seed,
        )
    )


def drive(w: World, ticks: int) -> None:
    """The reactive baseline at the wheel of every cart."""
    rc = {a: ReactiveController(Motion(w.config.speed, w.config.turn_deg)) for a in w.ids}
    for _ in range(ticks):
        s = w.sense()
        w.cargo.answer_here(s.tick, s.ids, s.poses, s.tasks)  # the idle carts answer the stations' calls
        w.step({a: rc[a].decide(b, d, g[0]) for a, b, d, g in zip(s.ids, s.bearings, s.distances, s.goals)})


def test_the_bearing_of_a_goal_is_the_scan_s_clockwise_from_the_heading():
    assert relative_bearing(10.0, 0.0, 0.0) == 0.0
    assert relative_bearing(0.0, 10.0, 0.0) == pytest.approx(90.0)  # +y is to the right (y grows down)
    assert relative_bearing(0.0, -10.0, 0.0) == pytest.approx(270.0)
    assert relative_bearing(10.0, 0.0, 90.0) == pytest.approx(270.0)  # heading down: +x is to the left
    assert relative_bearing(0.0, 0.0, 123.0) == 0.0
    for k in range(36):
        b = relative_bearing(math.cos(k), math.sin(k), 10.0 * k)
        assert 0.0 <= b < 360.0


def test_each_scan_carries_the_next_waypoint_and_the_look_ahead_predicts_it():
    w = scenario_world()
    m = Motion(w.config.speed, w.config.turn_deg)
    checked = 0
    for t in range(600):
        s = w.sense()
        assert len(s.goals) == len(s.ids)
        g = s.goals[0]
        a = (0, 1, 2)[t % 3]
        pb, pd = goal_after(g[0], g[1], a, m)
        w.step({0: a, 1: 0})
        g2 = w.sense().goals[0]
        if abs(g2[1] - g[1]) < 2.0:  # the same waypoint (not passed meanwhile)
            assert abs((pb - g2[0] + 180.0) % 360.0 - 180.0) < 1e-9 and abs(pd - g2[1]) < 1e-9
            checked += 1
    assert checked > 300


def test_carts_at_the_wheel_of_the_reactive_baseline_deliver_bags():
    w = scenario_world(n_agents=2)
    drive(w, 125 * 90)
    f = w.cargo.figures(w.tick)
    assert f["delivered"] >= 1 and f["bags"] >= f["delivered"] and f["delivery_s"]["p50"] > 0
    assert 0.0 < f["utilisation"] <= 1.0 and f["per_hour"] == pytest.approx(
        f["delivered"] / (w.tick / 125 / 3600), 1e-3
    )


def test_the_bags_are_in_the_digest_and_in_the_world_s_checkpoint():
    a, b = scenario_world(), scenario_world()
    drive(a, 2000)
    drive(b, 2000)
    assert a.digest_bytes() == b.digest_bytes()
    st = msgpack.unpackb(
        msgpack.packb(a.to_state()), raw=False, strict_map_key=False
    )  # as a checkpoint holds it
    c = World.from_state(a.config, st)
    assert c.digest_bytes() == a.digest_bytes() and c.cargo.figures(c.tick) == a.cargo.figures(a.tick)
    for w in (a, c):
        drive(w, 1500)
    assert c.digest_bytes() == a.digest_bytes()  # the restarted world goes on with the same bags
    a.cargo.dispatch.bags[-1:] = []  # a bag less: another digest
    assert a.digest_bytes() != c.digest_bytes()


def test_a_cart_that_leaves_mid_task_gives_its_bag_back_once():
    w = scenario_world(n_agents=2)
    d = w.cargo.dispatch
    t = 0
    while not any(d.bag_of.values()) and t < 125 * 120:
        drive(w, 25)
        t += 25
    cart = next(c for c, b in d.bag_of.items() if b is not None)
    bag = d.bag_of[cart]
    w.remove_agent(cart)
    assert d.bags[bag].cart is None and bag in d.queue[d.bags[bag].pickup]
    assert w.cargo.figures(w.tick)["reassigned"] == 1
    drive(w, 125 * 60)  # the other cart takes it
    assert d.bags[bag].cart is not None and w.cargo.figures(w.tick)["reassigned"] == 1


def test_a_world_without_stations_has_no_bags_and_no_goal_readings():
    w = World(WorldConfig(n_agents=3, n_obstacles=20, seed=2))
    assert w.cargo is None and w.sense().goals is None
    assert w.config.to_dict()["scenario"] == ""
    sc = load_scenario("hall")
    cfg = WorldConfig(
        width=sc.width,
        height=sc.height,
        n_obstacles=0,
        walls=sc.walls,
        depot=sc.depot,
        scenario=sc.to_json(),
        n_agents=2,
    )
    assert WorldConfig.from_dict(msgpack.unpackb(msgpack.packb(cfg.to_dict()), raw=False)) == cfg


@pytest.mark.parametrize(
    "spoil",
    [
        lambda st: st["cargo"].pop("dispatch"),
        lambda st: st["cargo"]["dispatch"]["bags"].append(
            [99, "nowhere", "dropoff-1", 0, None, None, None, None, 0]
        ),
        lambda st: st["cargo"]["dispatch"].__setitem__("rng", ["x"]),
        lambda st: st["cargo"]["guide"]["routes"].append([0, "depot", ["no-such-node"], 0, 0]),
        lambda st: st["cargo"]["dispatch"]["queue"].__setitem__("pickup-1", [12345]),
    ],
)
def test_a_checkpoint_whose_bags_do_not_fit_is_refused_in_one_line(spoil):
    from fleet.wire.errors import ConfigError

    w = scenario_world()
    drive(w, 2000)
    st = msgpack.unpackb(msgpack.packb(w.to_state()), raw=False, strict_map_key=False)
    spoil(st)
    with pytest.raises(ConfigError, match="not a world checkpoint"):
        World.from_state(w.config, st)


def test_viewers_see_the_stations_the_bags_and_each_cart_s_task():
    from fleet.wire.drawable import check_snapshot
    from fleet.wire.messages import decode
    from fleet.world.outbox import snapshot_message

    w = scenario_world(n_agents=3)
    drive(w, 125 * 40)
    snap = decode("snapshot", snapshot_message(w, {}))
    c = snap["cargo"]
    names = [s.name for s in load_scenario("open").stations]
    assert c["stations"]["name"] == names and set(c["stations"]["role"]) == {"pickup", "dropoff"}
    assert len(c["task"]) == 3 and set(c["task"]) <= {0, 1, 2}
    d = w.cargo.dispatch
    assert c["task"] == [d.task.get(a, 0) for a in w.ids] and c["bags"] == len(d.bags)
    assert sum(c["stations"]["waiting"]) == d.waiting()
    check_snapshot(snap)  # what the page may draw
    for spoil in (
        lambda c: c["task"].append(0),
        lambda c: c["stations"]["role"].__setitem__(0, "<b>"),
        lambda c: c["stations"]["xy"].__setitem__(0, [float("nan"), 1.0]),
        lambda c: c["stations"]["name"].__setitem__(0, "x" * 65),
        lambda c: c.__setitem__("bags", -1),
    ):
        bad = decode("snapshot", snapshot_message(w, {}))
        spoil(bad["cargo"])
        with pytest.raises((ValueError, KeyError, TypeError)):
            check_snapshot(bad)
    assert "cargo" not in World(WorldConfig(n_agents=2, n_obstacles=5)).snapshot()
