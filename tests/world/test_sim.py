"""The world: sensing, actions, Wait, leaves and respawns, collisions, commands, determinism."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.errors import CommandError, ConfigError
from fleet.wire.world_config import WorldConfig, parse_size
from fleet.world import sensing
from fleet.world.sensing import Sensor
from fleet.world.sim import World, colour_of


def empty_world(n_agents=1, **kw) -> World:
    cfg = WorldConfig(n_obstacles=0, n_agents=n_agents, border=False, **kw)
    return World(cfg)


def place(w: World, aid: int, x: float, y: float, heading_deg: float = 0.0) -> None:
    k = w.ids.index(aid)
    w.pos[k] = w.start_pos[k] = (x, y)
    turns = heading_deg / w.config.turn_deg
    assert turns == int(turns), "headings are whole turn steps"
    w.turns[k] = w.start_turns[k] = int(turns) % w.directions


def brute_scan(w: World, aid: int) -> list[tuple[float, float]]:
    k = w.ids.index(aid)
    p, th = w.pos[k], w.heading[k]
    out = []
    objs = [(xy, r) for xy, r in zip(w.obs_xy, w.obs_r)]
    objs += [(w.pos[j], w.config.agent_size / 2) for j in range(len(w.ids)) if j != k]
    for xy, r in objs:
        d = math.hypot(*(xy - p))
        if w.config.distance == "surface":
            d = max(0.0, d - r)
        if d < w.config.sensor_range:
            b = (math.degrees(math.atan2(xy[1] - p[1], xy[0] - p[0]) - th)) % 360.0
            out.append((float(d), float(b)))
    return sorted(out)


def assert_scans_match_brute_force(w: World, seed: int, ticks: int) -> None:
    """Every deciding agent's scan equals the brute-force one, over a few random ticks."""
    rng = np.random.default_rng(seed)
    for _ in range(ticks):
        s = w.sense()
        for aid, b, d in zip(s.ids, s.bearings, s.distances):
            got = np.array(sorted(zip(d, b))).reshape(-1, 2)
            want = np.array(brute_scan(w, aid)).reshape(-1, 2)
            assert got.shape == want.shape
            np.testing.assert_allclose(got[:, 0], want[:, 0], atol=1e-9)
            wrap = (got[:, 1] - want[:, 1] + 180.0) % 360.0 - 180.0  # angular difference
            np.testing.assert_allclose(wrap, 0.0, atol=1e-9)
        w.step({aid: int(rng.integers(0, 3)) for aid in s.ids})


def test_default_world_matches_the_paper():
    w = World(WorldConfig())
    assert (w.width, w.height) == (1184.0, 761.0)
    assert int((~w.obs_border).sum()) == 250 and len(w.ids) == 25
    assert w.obs_border.sum() > 150  # lines of obstacles on the four edges
    xy = w.obs_xy[w.obs_border]
    on_edge = (
        np.isclose(xy[:, 0], 0)
        | np.isclose(xy[:, 0], w.width)
        | np.isclose(xy[:, 1], 0)
        | np.isclose(xy[:, 1], w.height)
    )
    assert on_edge.all()
    gaps = np.diff(np.sort(xy[np.isclose(xy[:, 1], 0), 0]))
    assert gaps == pytest.approx(20.0, rel=0.05)


def test_bearing_is_clockwise_from_heading_in_agent_frame():
    w = empty_world()
    place(w, 0, 500, 300, heading_deg=0)  # heading +x (east on screen)
    w.add_obstacle(500, 350)  # below on screen = to the agent's right
    w.add_obstacle(450, 300)  # behind
    s = w.sense()
    got = sorted(zip(s.bearings[0], s.distances[0]))
    assert got[0] == pytest.approx((90.0, 50.0))  # centre to centre (formulas 3 and 4)
    assert got[1] == pytest.approx((180.0, 50.0))
    w.turns[0] = 9  # 90 degrees: now heading down, the first is in front
    s = w.sense()
    assert sorted(s.bearings[0])[0] == pytest.approx(0.0, abs=1e-9)


def test_agents_see_each_other_not_themselves():
    w = empty_world(2)
    place(w, 0, 100, 100)
    place(w, 1, 130, 100)
    s = w.sense()
    assert s.distances == [[pytest.approx(30.0)], [pytest.approx(30.0)]]
    assert s.bearings[0] == [pytest.approx(0.0)] and s.bearings[1] == [pytest.approx(180.0)]


@pytest.mark.parametrize("mode,want", [("centre", 40.0), ("surface", 35.0)])
def test_distance_runs_to_the_centre_or_to_the_surface(mode, want):
    w = empty_world(2, distance=mode)
    place(w, 0, 300, 300)
    place(w, 1, 300, 360)  # another agent, 60 px below: a disc of radius 5
    w.add_obstacle(340, 300, 5)
    s = w.sense()
    assert sorted(s.distances[0]) == [pytest.approx(want), pytest.approx(want + 20.0)]


@pytest.mark.parametrize("mode", ["centre", "surface"])
@pytest.mark.parametrize("heading", [0.0, 90.0, 200.0, 350.0])
def test_an_agent_exactly_on_an_obstacle_sees_it_at_bearing_0_distance_0(mode, heading):
    # atan2(0, 0) is no direction: the sensor says bearing 0 whatever the heading (and the
    # zeros' signs), so the observation is defined (docs/paper.md, interpretation 14)
    w = empty_world(1, distance=mode)
    place(w, 0, 300, 300, heading_deg=heading)
    w.add_obstacle(300, 300, 5)
    s = w.sense()
    assert s.distances[0] == [0.0] and s.bearings[0] == [0.0]
    ev = w.step({0: WAIT})
    assert ev.collided == [0]


def test_inside_a_disc_the_surface_reading_is_0_with_the_bearing_to_its_centre():
    w = empty_world(1, distance="surface")
    place(w, 0, 300, 300, heading_deg=0)
    w.add_obstacle(300, 303, 5)  # centre 3 px to the agent's right, inside the disc
    s = w.sense()
    assert s.distances[0] == [0.0] and s.bearings[0] == [pytest.approx(90.0)]


@pytest.mark.parametrize("mode,far,near", [("centre", 10.0, 9.99), ("surface", 15.0, 14.99)])
def test_collision_is_closer_than_10_px_to_the_sensed_distance(mode, far, near):
    # centre: the nearest centre closer than 10 px (the paper's "less than 10 pixels away from
    # an obstacle"); surface: the nearest disc's edge closer than 10 px
    for gap, hit in ((far, False), (near, True)):
        w = empty_world(1, distance=mode)
        place(w, 0, 300, 300, heading_deg=180)
        w.add_obstacle(300 + gap, 300, 5)
        w.sense()
        assert w.step({0: WAIT}).collided == ([0] if hit else [])


@pytest.mark.parametrize("mode", ["centre", "surface"])
@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 12), st.integers(0, 120), st.booleans())
def test_grid_scan_equals_brute_force(mode, seed, agents, obstacles, border):
    w = World(
        WorldConfig(
            width=500,
            height=300,
            n_obstacles=obstacles,
            n_agents=agents,
            border=border,
            seed=seed,
            distance=mode,
        )
    )
    assert_scans_match_brute_force(w, seed, ticks=3)


@pytest.mark.parametrize("mode", ["centre", "surface"])
@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000), st.integers(64, 150))
def test_agent_grid_scan_equals_brute_force(mode, seed, agents):
    # from AGENT_GRID_MIN agents on, agents find each other through a grid: same scans
    w = World(WorldConfig(width=700, height=450, n_obstacles=60, n_agents=agents, seed=seed, distance=mode))
    assert_scans_match_brute_force(w, seed, ticks=2)


def test_turns_rotate_heading_by_turn_step():
    w = empty_world(3)
    for aid, y in zip(range(3), (100, 200, 300)):
        place(w, aid, 100, y)
    w.sense()
    w.step({0: TURN_LEFT, 1: TURN_RIGHT, 2: KEEP_GOING})
    assert math.degrees(w.heading[0]) == pytest.approx(350.0)
    assert math.degrees(w.heading[1]) == pytest.approx(10.0)
    assert w.heading[2] == 0.0
    # rotation first, then translation along the new heading
    assert w.pos[1] == pytest.approx((100 + math.cos(math.radians(10)), 200 + math.sin(math.radians(10))))
    assert w.pos[2] == pytest.approx((101, 300))


def test_wait_freezes_for_wait_ticks():
    w = empty_world(1, wait_ticks=10)
    place(w, 0, 300, 300)
    assert w.sense().ids == [0]
    ev = w.step({0: WAIT})
    assert ev.moved == []
    for _ in range(9):  # 9 more ticks without a decision or a move
        assert w.sense().ids == []
        assert w.step({}).moved == []
    assert tuple(w.pos[0]) == (300, 300)
    assert w.sense().ids == [0]  # the 11th tick: it decides again
    assert w.step({0: KEEP_GOING}).moved == [0]


def test_wait_disabled_means_no_freeze():
    w = empty_world(1, wait_enabled=False)
    place(w, 0, 300, 300)
    w.sense()
    assert w.step({0: WAIT}).moved == [0]


def test_leave_respawns_at_start_and_is_counted():
    w = empty_world(1)
    place(w, 0, 1183.5, 400, heading_deg=0)
    w.sense()
    ev = w.step({0: KEEP_GOING})
    assert ev.left == [0]
    assert tuple(w.pos[0]) == (1183.5, 400) and w.heading[0] == 0.0
    assert w.sense().respawned == [True]
    assert w.sense().respawned == [False]  # reported once


@pytest.mark.parametrize("mode,want", [("start", 0.0), ("keep", 10.0)])
def test_respawn_heading_is_the_start_one_or_kept(mode, want):
    w = empty_world(1, respawn_heading=mode)
    place(w, 0, 1183.5, 400, heading_deg=0)
    w.sense()
    assert w.step({0: TURN_RIGHT}).left == [0]  # turned to 10 degrees, then out
    assert tuple(w.pos[0]) == (1183.5, 400)
    assert math.degrees(w.heading[0]) == pytest.approx(want)


def test_unknown_geometry_readings_are_refused():
    with pytest.raises(ConfigError, match="distance"):
        WorldConfig(distance="edge")
    with pytest.raises(ConfigError, match="respawn_heading"):
        WorldConfig(respawn_heading="random")


def test_missing_action_keeps_going():
    w = empty_world(1)
    place(w, 0, 300, 300)
    w.sense()
    ev = w.step({})
    assert ev.missing == [0] and ev.moved == [0]


def test_an_array_of_one_action_per_slot_steps_as_the_dict_of_them_does():
    # fleet.env's form: every agent's action by slot (the waiting ones' ignored, as in a dict)
    a, b = (
        World(WorldConfig(n_agents=80, n_obstacles=400, width=1500.0, height=1000.0, seed=3))
        for _ in range(2)
    )
    rng = np.random.default_rng(3)
    for _ in range(40):
        acts = rng.integers(0, 4, 80)
        ea, eb = a.step(dict(zip(a.ids, acts.tolist()))), b.step(acts)
        assert (ea.decided, ea.moved, ea.collided, ea.left) == (eb.decided, eb.moved, eb.collided, eb.left)
    assert a.pos.tobytes() == b.pos.tobytes() and a.turns.tobytes() == b.turns.tobytes()
    assert (a.frozen > 0).any()  # (some were in a Wait, whose actions both ignored)
    tick, pos = b.tick, b.pos.copy()
    for bad in (np.zeros(79, np.int64), np.zeros(80), np.zeros((80, 1), np.int64)):
        with pytest.raises(ValueError, match="one integer per agent"):
            b.step(bad)
    assert b.tick == tick and b.pos.tobytes() == pos.tobytes()  # refused before anything changed


def test_collisions_and_collision_events():
    w = empty_world(1)
    place(w, 0, 300, 300, heading_deg=90)  # moving down, away along +y
    w.add_obstacle(308, 300, 5)  # surface 3 px away: closer than 10
    w.sense()
    ev = w.step({0: KEEP_GOING})
    assert ev.collided == [0] and ev.entered == [0]
    w.sense()
    ev = w.step({0: KEEP_GOING})
    assert ev.collided == [0] and ev.entered == []  # still in it: not a new event
    for _ in range(20):
        w.sense()
        ev = w.step({0: KEEP_GOING})
    assert ev.collided == []


@pytest.mark.parametrize("mode", ["centre", "surface"])
def test_a_collision_step_is_obstacle_caused_when_a_static_obstacle_is_that_close(mode):
    w = empty_world(3, distance=mode)
    place(w, 0, 300, 300, heading_deg=90)
    w.add_obstacle(
        300 - 8 - (5 if mode == "surface" else 0), 300, 5
    )  # an obstacle 8 px away: obstacle-caused
    place(w, 1, 600, 300, heading_deg=90)
    place(w, 2, 600 + 8 + (5 if mode == "surface" else 0), 300, heading_deg=90)  # agents alone, 8 px apart
    w.add_obstacle(600, 300 - 40, 5)  # in range but 40 px away: not a cause
    w.sense()
    ev = w.step({0: WAIT, 1: WAIT, 2: WAIT})
    assert sorted(ev.collided) == [0, 1, 2] and ev.by_obstacle == [0]
    # an agent with both an obstacle and an agent that close: obstacle-caused (coordination alone
    # cannot remove it); the other agent, 8 px from it and 11.3 px from the obstacle: agent-caused
    w = empty_world(2, distance=mode)
    gap = 8 + (5 if mode == "surface" else 0)
    place(w, 0, 300, 300, heading_deg=90)
    w.add_obstacle(300 - gap, 300, 5)
    place(w, 1, 300, 300 - gap, heading_deg=90)
    w.sense()
    ev = w.step({0: WAIT, 1: WAIT})
    assert sorted(ev.collided) == [0, 1] and ev.by_obstacle == [0]


@pytest.mark.parametrize("mode", ["centre", "surface"])
def test_the_collision_split_is_the_same_read_as_lists_as_arrays_and_from_the_dense_scan(monkeypatch, mode):
    # Sensing.obstacle_within (World._by_obstacle's) reads a small fleet's dense scan's nearest
    # obstacle of each row (Sensing.near), else its flat scans as lists, a large one's with numpy: the three
    # ways on the same crowded worlds, tick by tick, give the same split
    assert (
        len(World(WorldConfig(n_agents=60, n_obstacles=400, seed=5)).sense().near) == 60
    )  # (dense: a row each)

    def splits(limit, dense):
        monkeypatch.setattr(sensing, "SPLIT_AS_LISTS", limit)
        w = World(WorldConfig(n_agents=60, n_obstacles=400, seed=5, distance=mode))
        out = []
        for t in range(150):
            s = w.sense()
            if not dense:
                s.near = None
            ev = w.step({k: (t + k) % 4 for k in w.ids})
            out.append((sorted(ev.collided), ev.by_obstacle))
        return out

    matrix, lists, arrays = splits(10**9, True), splits(10**9, False), splits(0, False)
    assert matrix == lists == arrays
    assert (
        sum(len(b) for _, b in lists) > 0 and sum(len(c) - len(b) for c, b in lists) > 0
    )  # both causes seen


@pytest.mark.parametrize("limit", [0, 10**9])
def test_obstacle_within_is_each_scan_s_obstacles_nearest_against_the_distance(monkeypatch, limit):
    # random flat scans, empty ones among them, any rows: whether a row's obstacle entries (its
    # first n_obstacles) hold one closer than near, as the plain loop over each scan says
    monkeypatch.setattr(sensing, "SPLIT_AS_LISTS", limit)
    rng = np.random.default_rng(11)
    for _ in range(200):
        counts = rng.integers(0, 6, rng.integers(1, 30)) * (rng.random() < 0.9)
        bounds = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        n_obs = (counts * rng.random(len(counts))).astype(np.int64)
        fd = rng.random(int(bounds[-1])) * 40.0
        rows = np.flatnonzero(rng.random(len(counts)) < 0.6)
        want = [bool(n_obs[r]) and fd[bounds[r] : bounds[r] + n_obs[r]].min() < 10.0 for r in rows.tolist()]
        got = sensing._obstacle_within(fd, bounds, n_obs, rows, 10.0)
        assert got.dtype == bool and got.tolist() == want


def test_commands_add_remove_resize():
    w = World(WorldConfig(n_agents=2, seed=3))
    n = w.n_obstacles
    oid = w.add_obstacle(100.0, 100.0)
    assert w.n_obstacles == n + 1 and oid in w.obs_id
    assert w.remove_obstacle(x=101.0, y=100.0) == oid
    assert w.n_obstacles == n
    with pytest.raises(CommandError, match="outside"):
        w.add_obstacle(5000.0, 10.0)
    with pytest.raises(CommandError, match="finite"):
        w.add_obstacle(float("nan"), 10.0)
    with pytest.raises(CommandError, match="radius"):
        w.add_obstacle(10.0, 10.0, radius=-1)
    with pytest.raises(CommandError, match="no obstacle with id"):
        w.remove_obstacle(obstacle_id=10**9)
    with pytest.raises(CommandError, match="resize refused"):
        w.resize(0, 0)
    random_before = int((~w.obs_border).sum())
    info = w.resize(584, 361)
    assert (w.width, w.height) == (584, 361)
    assert int((~w.obs_border).sum()) == random_before - info["removed_obstacles"]
    assert (w.obs_xy[:, 0] <= 584).all() and (w.obs_xy[:, 1] <= 361).all()
    assert ((w.pos >= 0) & (w.pos < [584, 361])).all()
    s = w.sense()
    assert all(d < 100 for ds in s.distances for d in ds)


def test_added_obstacle_is_sensed():
    w = empty_world(1)
    place(w, 0, 300, 300)
    assert w.sense().distances == [[]]
    w.add_obstacle(340, 300, 5)
    assert w.sense().distances[0] == [pytest.approx(40.0)]


def test_late_joiner_and_removal():
    w = World(WorldConfig(n_agents=3, seed=1))
    w.add_agent(7)
    assert w.ids == [0, 1, 2, 7]
    assert 7 in w.sense().ids
    w.remove_agent(1)
    assert w.ids == [0, 2, 7] and 1 not in w.sense().ids
    with pytest.raises(CommandError):
        w.add_agent(7)


def run_random(seed, ticks=200):
    w = World(WorldConfig(seed=seed, n_agents=10, n_obstacles=100))
    rng = np.random.default_rng(99)
    for _ in range(ticks):
        s = w.sense()
        w.step({aid: int(rng.integers(0, 4)) for aid in s.ids})
    return w.digest_bytes()


def test_same_seed_same_world_other_seed_other_world():
    assert run_random(5) == run_random(5)
    assert run_random(5) != run_random(6)


@pytest.mark.parametrize(
    "kw",
    [
        {"width": 0},
        {"n_agents": -1},
        {"tick_rate": 0},
        {"speed": float("inf")},
        {"turn_deg": 180},
        {"collision_distance": 500},
        {"wait_ticks": 0},
    ],
    ids=str,
)
def test_bad_config(kw):
    with pytest.raises(ConfigError):
        WorldConfig(**kw)


@pytest.mark.parametrize("text", ["", "100", "0x5", "axb", "10x-3", "1e3x100"])
def test_bad_size(text):
    with pytest.raises(ConfigError):
        parse_size(text)


def test_parse_size():
    assert parse_size("884x561") == (884, 561)


def test_snapshot_has_every_agent_with_a_stable_colour():
    w = World(WorldConfig(n_agents=3, n_obstacles=5, seed=2))
    snap = w.snapshot()
    assert snap["agents"]["id"] == [0, 1, 2] and len(snap["agents"]["xy"]) == 3
    assert snap["agents"]["colour"] == [colour_of(0), colour_of(1), colour_of(2)]
    assert len(set(snap["agents"]["colour"])) == 3 and colour_of(1).startswith("#")
    assert len(snap["obstacles"]["id"]) == w.n_obstacles


def test_a_returning_agent_keeps_its_start_pose():
    w = World(WorldConfig(n_agents=3, n_obstacles=40, seed=4))
    k = w.ids.index(1)
    start, heading = w.start_pos[k].copy(), int(w.start_turns[k])
    for _ in range(50):
        w.sense()
        w.step({})
    w.remove_agent(1)
    w.add_agent(1)
    k = w.ids.index(1)
    assert tuple(w.start_pos[k]) == tuple(start) and w.start_turns[k] == heading
    assert tuple(w.pos[k]) == tuple(start)


def test_a_world_restored_from_its_state_continues_the_same_run():
    import msgpack

    from fleet.world.sim import state_packed

    cfg = WorldConfig(width=500, height=300, n_obstacles=40, n_agents=6, seed=9)
    a = World(cfg)
    rng = np.random.default_rng(1)
    acts = [{aid: int(rng.integers(0, 4)) for aid in range(6)} for _ in range(300)]
    for t in range(150):
        a.sense()
        a.step(acts[t])
    a.add_obstacle(100, 100)
    a.remove_agent(4)
    st = msgpack.unpackb(msgpack.packb(a.to_state()))  # as lists ...
    b = World.from_state(cfg, st)
    assert b.digest_bytes() == a.digest_bytes() and b.tick == 150
    packed = msgpack.unpackb(
        msgpack.packb(state_packed(a.to_state(lists=False)))
    )  # ... and as the node writes it
    assert World.from_state(cfg, packed).digest_bytes() == a.digest_bytes()
    for t in range(150, 300):
        for w in (a, b):
            w.sense()
            w.step(acts[t])
    b.add_agent(4)
    a.add_agent(4)  # a returning agent: its start pose kept
    assert b.digest_bytes() == a.digest_bytes()


def test_a_bad_world_state_is_refused():
    from fleet.wire.errors import ConfigError
    from fleet.world.sim import state_packed

    cfg = WorldConfig(width=500, height=300, n_obstacles=10, n_agents=2, seed=9)
    st = World(cfg).to_state()
    packed = state_packed(World(cfg).to_state(lists=False))
    for broken in (
        {**st, "pos": st["pos"][:1]},
        {k: v for k, v in st.items() if k != "tick"},
        {**st, "ids": "x"},
        {**packed, "pos": {**packed["pos"], "data": b"123"}},
        {**packed, "frozen": {**packed["frozen"], "dtype": "<f8"}},
    ):
        with pytest.raises(ConfigError):
            World.from_state(cfg, broken)


def scalar_spots(w: World, ids) -> list:
    """The free spots and headings drawn one candidate at a time, as fleet first did: the
    reference the batched placement must equal exactly."""
    margin = 2 * w.config.collision_distance
    lo = min(margin, w.width / 4), min(margin, w.height / 4)
    placed, out = [], []
    for aid in ids:
        rng = w.spawner.agent_rng(aid)
        p = None
        for _ in range(2000):
            p = np.array([rng.uniform(lo[0], w.width - lo[0]), rng.uniform(lo[1], w.height - lo[1])])
            d_obs = np.hypot(*(w.obs_xy - p).T) - w.obs_r if w.n_obstacles else np.array([np.inf])
            pos = np.array(placed).reshape(-1, 2)
            d_ag = np.hypot(*(pos - p).T) - w.config.agent_size / 2 if len(pos) else np.array([np.inf])
            if min(d_obs.min(), d_ag.min()) >= margin:
                break
        placed.append(p)
        out.append((tuple(p), int(rng.integers(w.directions))))
    return out


@pytest.mark.parametrize(
    "size,agents,obstacles",
    [
        ((1184, 761), 25, 250),
        pytest.param(
            (400, 300), 60, 300, marks=pytest.mark.slow
        ),  # (crowded: every candidate tried, seconds)
        pytest.param((200, 150), 40, 120, marks=pytest.mark.slow),
        ((3000, 2000), 300, 4000),
    ],
)
def test_batched_placement_draws_exactly_what_one_by_one_would(size, agents, obstacles):
    # the crowded cases exhaust candidates and fall back to the last one: the same too
    w = World(WorldConfig(width=size[0], height=size[1], n_agents=agents, n_obstacles=obstacles, seed=5))
    got = [(tuple(p), h) for p, h in zip(w.start_pos, w.start_turns.tolist())]
    assert got == scalar_spots(World(w.config, agent_ids=[]), range(agents))


def test_agents_that_cannot_fit_are_refused_at_once():
    with pytest.raises(ConfigError, match="at most 9010"):
        WorldConfig(n_agents=100_000)


@pytest.mark.parametrize(
    "agents, obstacles, size, ticks", [(12, 60, (400.0, 300.0), 60), (500, 5000, (3000.0, 1900.0), 30)]
)
def test_sense_all_is_sense_and_look_in_one_scan(agents, obstacles, size, ticks):
    # the environments' observation: every agent's scan, the deciding ones' for the world (cut
    # from the whole only when read: the collisions' split reads the whole's entries), a small
    # fleet's dense scan and a large one's pairs, whose collisions split on arrays
    import numpy as np

    cfg = WorldConfig(n_agents=agents, n_obstacles=obstacles, width=size[0], height=size[1], seed=4)
    a, b = World(cfg), World(cfg)
    rng, by_obstacle, uncut = np.random.default_rng(4), 0, 0
    for t in range(ticks):
        part, whole = a.sense_all()
        looked = b.look(np.arange(len(b.ids)))
        sensed = b.sense()
        acts = {aid: int(rng.integers(0, 4)) for aid in part.ids}
        ea, eb = a.step(acts), b.step(acts)  # (before part's entries are read: the split reads the whole)
        if isinstance(part, sensing.RowsOf):  # a strict subset, still not cut after the world's step
            with pytest.raises(AttributeError):
                sensing.Sensing.flat_d.__get__(part)  # (the slot itself, not the cut that reading would make)
            uncut += 1
        assert ea.collided == eb.collided and ea.left == eb.left and ea.by_obstacle == eb.by_obstacle
        by_obstacle += len(ea.by_obstacle)
        assert (
            part.ids == sensed.ids and part.bearings == sensed.bearings and part.distances == sensed.distances
        )
        assert (
            part.bounds.tolist() == sensed.bounds.tolist()
            and part.n_obstacles.tolist() == sensed.n_obstacles.tolist()
        )
        assert (
            part.flat_b.tobytes() == sensed.flat_b.tobytes()
            and part.flat_d.tobytes() == sensed.flat_d.tobytes()
        )
        assert part.respawned == sensed.respawned
        assert whole.bearings == looked.bearings and whole.distances == looked.distances
    assert a.digest_bytes() == b.digest_bytes() and (a.frozen > 0).any()
    assert by_obstacle > 0 and uncut > 0 and (agents < 100 or len(whole.flat_d) > sensing.SPLIT_AS_LISTS)


def greedy_lattice_packing(w: World, step: float = 1.0) -> int:
    """Agents placed greedily on a fine lattice by the free-spot rules: a packing the room bound
    must not be under."""
    m = 2 * w.config.collision_distance
    s = m + w.config.agent_size / 2
    lo = min(m, w.width / 4), min(m, w.height / 4)
    xs, ys = np.meshgrid(np.arange(lo[0], w.width - lo[0], step), np.arange(lo[1], w.height - lo[1], step))
    xs, ys = xs.ravel(), ys.ravel()
    ok = w.spawner.clearance(xs, ys, m, w.layout) >= m
    placed = []
    for x, y in zip(xs[ok].tolist(), ys[ok].tolist()):
        if all((x - px) ** 2 + (y - py) ** 2 >= s * s for px, py in placed[-400:]):
            placed.append((x, y))
    return len(placed)


@pytest.mark.parametrize("obstacles", [0, 40, 400])
def test_the_room_for_agents_is_an_upper_bound(obstacles):
    w = World(WorldConfig(width=300, height=200, n_agents=0, n_obstacles=obstacles, seed=2))
    packed = greedy_lattice_packing(w)
    room = w.room_for_agents()
    assert packed <= room <= w.room_for_agents(obstacles=False)
    assert room < 3 * packed + 5  # and not a useless one


def test_a_density_free_spots_cannot_exist_for_is_refused_and_a_crowded_one_built():
    with pytest.raises(
        ConfigError, match="5000 agents cannot each get a spot 25 px from the others.*at most 1776"
    ):
        World(WorldConfig(n_agents=5000))
    w = World(WorldConfig(n_agents=1000, n_obstacles=2500, seed=1))  # crowded: built, some close to obstacles
    assert len(w.ids) == 1000 and w.room_for_agents() < 1000
    assert (w.spawner.clearance(w.pos[:, 0], w.pos[:, 1], 20.0, w.layout) < 20.0).any()


def test_the_spawn_raster_only_skips_candidates_that_are_too_close():
    w = World(WorldConfig(n_agents=0, n_obstacles=2500, seed=3))
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(0, w.width, 200_000), rng.uniform(0, w.height, 200_000)
    exact = w.spawner.clearance(xs, ys, 20.0, w.layout) >= 20.0
    assert w.spawner.spawn_raster(20.0, 10**9, w.layout) is not None  # enough candidates: the raster is built
    assert (
        (w.spawner.clear_of_obstacles(xs, ys, 20.0, w.layout) == exact).all()
        and exact.any()
        and not exact.all()
    )


@pytest.mark.parametrize("mode", ["centre", "surface"])
@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 63), st.integers(0, 300), st.booleans())
def test_the_dense_and_the_pairs_scans_are_the_same_to_the_bit(mode, seed, agents, obstacles, border):
    # a fleet under AGENT_GRID_MIN scans with dense matrices (from it on, flat pairs, whose
    # agents come cell by cell): below it, the pairs list the agents in slot order too, and the
    # two give the same numbers in the same order
    w = World(
        WorldConfig(
            width=600,
            height=400,
            n_obstacles=obstacles,
            n_agents=agents,
            border=border,
            seed=seed,
            distance=mode,
        )
    )
    rng = np.random.default_rng(seed)
    for t in range(4):
        who = np.flatnonzero(rng.random(len(w.ids)) < 0.7)  # any subset of slots, as look() takes
        dense = w.sensor.scan_dense(who, w.pos, w.turns, w.layout)
        pairs = w.sensor.scan_pairs(who, w.pos, w.turns, w.layout)
        for a, b in zip(dense[:5], pairs[:5]):  # (each scan's nearest obstacle: the dense scan's alone)
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
        assert len(dense.near) == len(who)
        w.sense()
        w.step({aid: int(rng.integers(0, 4)) for aid in w.ids})


@pytest.mark.parametrize("agents", [25, 300])
def test_the_sensor_returns_its_scan_and_sets_nothing_on_the_world(agents):
    # the world's sensor (a small fleet's dense scan, a large one's pairs) gives a Scan of the
    # arrays it is given and writes none of them: the world's sense() is that scan, with the
    # world's own bookkeeping (its respawn flags, its last scan) beside it
    w = World(WorldConfig(n_agents=agents, n_obstacles=10 * agents, width=3000, height=1900, seed=6))
    w.sense()
    w.step({aid: WAIT if aid % 3 == 0 else KEEP_GOING for aid in w.ids})  # (some wait: not all decide)
    deciding = np.flatnonzero(w.frozen == 0)
    attributes = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in vars(w).items()}
    scan = w.sensor.scan(deciding, w.pos, w.turns, w.layout)
    assert isinstance(scan, sensing.Scan) and len(scan.nearest) == len(scan.n_obstacles) == len(deciding)
    assert vars(w).keys() == attributes.keys()
    for k, v in vars(w).items():
        assert v.tobytes() == attributes[k].tobytes() if isinstance(v, np.ndarray) else v is attributes[k]
    s = w.sense()
    assert s.ids == [w.ids[k] for k in deciding.tolist()] and 0 < len(deciding) < agents
    for got, want in zip(
        (s.flat_b, s.flat_d, s.bounds, s.n_obstacles),
        (scan.flat_b, scan.flat_d, scan.bounds, scan.n_obstacles),
    ):
        assert got.tobytes() == want.tobytes()
    # (each scan's nearest obstacle: the dense scan's and the compiled one's, not numpy's pairs')
    assert (s.near is None) == (scan.near is None) and (
        s.near is not None or agents >= sensing.AGENT_GRID_MIN
    )


@pytest.mark.parametrize("mode", ["centre", "surface"])
def test_the_dense_scan_s_kept_neighbourhoods_give_what_a_fresh_scan_gives(mode):
    # the dense scan keeps its obstacle columns while the agents' cells and the obstacles stay:
    # over ticks in which agents move, wait (other deciders), cross cells, and obstacles are
    # added and removed, every scan equals one with nothing kept, and the kept ones were used
    w = World(WorldConfig(n_agents=25, seed=4, distance=mode))
    rng, kept = np.random.default_rng(4), 0
    for t in range(400):
        if t in (100, 250):
            w.add_obstacle(float(w.pos[0, 0]) + 30.0, float(w.pos[0, 1]), 6.0)
        if t == 300:
            w.remove_obstacle(int(w.obs_id[-1]))
        who = np.nonzero(w.frozen == 0)[0]
        before = w.sensor._hoods
        got = w.sensor.scan_dense(who, w.pos, w.turns, w.layout)
        kept += before is not None and w.sensor._hoods is before
        fresh = Sensor(w.config, w.turn_degrees).scan_dense(who, w.pos, w.turns, w.layout)  # (nothing kept)
        assert all(a.tobytes() == b.tobytes() for a, b in zip(got, fresh)), t
        w.sense()
        w.step({aid: int(rng.integers(0, 4)) for aid in w.ids})
    assert 50 < kept < 400


@pytest.mark.parametrize("obstacles", [0, 40])
def test_a_world_whose_agents_all_left_still_senses_and_steps(obstacles):
    # every agent gone (their processes died): the scan has no rows and no columns of agents
    w = World(WorldConfig(n_agents=3, n_obstacles=obstacles, seed=2))
    w.sense()
    w.step({})
    for aid in list(w.ids):
        w.remove_agent(aid)
    s = w.sense()
    assert s.ids == [] and len(s.flat_b) == 0 and s.bounds.tolist() == [0]
    assert w.step({}).decided == [] and w.look(np.arange(0)).ids == []


def test_a_small_fleet_beside_a_crowded_neighbourhood_scans_as_pairs_with_the_same_numbers(monkeypatch):
    # one agent's neighbourhood holds 3,000 obstacles, the others' none: padding every row to it
    # would be wasteful, so the small fleet scans as pairs (which say the same)
    from fleet.world import sim

    w = World(WorldConfig(width=6000, height=1200, n_agents=40, n_obstacles=0, border=False, seed=2))
    for k in range(39):
        place(w, k, 100 + 140 * (k % 13), 200 + 300 * (k // 13))
    place(w, 39, 5800, 600)
    for i in range(3000):
        w.add_obstacle(5700 + (i % 60) * 3.0, 520 + (i // 60) * 3.0, 1.0)
    every = np.arange(40)
    grid = w.sensor.grid(w.layout)
    cnt = grid[4][w.sensor._cells_of(w.pos, *grid[:3])]
    assert len(every) * cnt.max() > sim.DENSE_PADDING * cnt.sum() + sim.DENSE_SLACK
    want = w.sensor.scan_pairs(every, w.pos, w.turns, w.layout)
    pairs, calls = Sensor.scan_pairs, []

    def counted(self, slots, *rest):
        calls.append(len(slots))
        return pairs(self, slots, *rest)

    monkeypatch.setattr(Sensor, "scan_pairs", counted)
    got = w.sensor.scan(every, w.pos, w.turns, w.layout)
    assert calls == [40]
    for a, b in zip(got, want):
        assert a is b is None or a.tobytes() == b.tobytes()
    assert got.n_obstacles[39] > 100 and got.n_obstacles[:39].tolist() == [0] * 39


def test_a_running_world_takes_at_most_max_added_obstacles_by_command():
    # 3,000 dashboard clicks were once all taken: a running world takes MAX_ADDED_OBSTACLES by
    # command (its own API, which tests and tools use, is bounded by MAX_OBSTACLES only)
    from fleet.world import commands

    w = World(WorldConfig(n_agents=1, n_obstacles=0, seed=1))
    before = w.n_obstacles
    for k in range(commands.MAX_ADDED_OBSTACLES):
        reply, _ = commands.apply_command(
            w, {"cmd": "add_obstacle", "x": 50.0 + k % 900, "y": 50.0 + (k // 900) * 20, "r": 1.0}
        )
        assert reply["ok"], reply
    reply, _ = commands.apply_command(w, {"cmd": "add_obstacle", "x": 60.0, "y": 60.0, "r": 1.0})
    assert not reply["ok"] and "no more obstacles" in reply["error"]
    assert w.n_obstacles == before + commands.MAX_ADDED_OBSTACLES
    w.add_obstacle(70.0, 70.0, 1.0)  # (the API itself is not capped at 1,000)
