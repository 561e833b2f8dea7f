"""Nothing is placed in overlap under ``contact = "block"`` (issue 47, item 3): start spots,
returning agents, the depot's spots, carts a resize moves, and obstacles added at run time
(refused over a cart); under "pass" every spot is the one it always was."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.wire.errors import ConfigError
from fleet.wire.scenario import load_scenario, shipped_path
from fleet.wire.world_config import WorldConfig
from fleet.world import spawn
from fleet.world.commands import apply_command
from fleet.world.sim import World
from fleet.world.spawn import AgentHash


def brute_overlaps(w: World) -> dict:
    """Every overlap of the carts' discs, counted the long way (every pair, every shape): carts
    with carts, with the obstacle discs, with the walls' capsules, with the border's band."""
    cfg, p = w.config, w.pos
    r = cfg.agent_size / 2
    d = p[:, None, :] - p[None, :, :]
    d2 = (d * d).sum(-1)
    carts = int(np.triu(d2 < (2 * r) * (2 * r), 1).sum())
    free = ~w.obs_border
    o = p[:, None, :] - w.obs_xy[free][None, :, :]
    reach = r + w.obs_r[free][None, :]
    obstacles = int(((o * o).sum(-1) < reach * reach).sum())
    walls = 0
    if cfg.walls:
        seg = np.array(cfg.walls, dtype=float)
        a, b = seg[None, :, :2], seg[None, :, 2:]
        ab, ap = b - a, p[:, None, :] - a
        t = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
        q = p[:, None, :] - (a + t[..., None] * ab)
        walls = int(((q * q).sum(-1) < (r + cfg.obstacle_radius) ** 2).sum())
    lo = cfg.obstacle_radius + r
    border = int(
        ((p[:, 0] < lo) | (p[:, 0] > w.width - lo) | (p[:, 1] < lo) | (p[:, 1] > w.height - lo)).sum()
    )
    return {"carts": carts, "obstacles": obstacles, "walls": walls, "border": border}


def clean(w: World) -> bool:
    """No overlap, by the world's own Contact and by the long count."""
    c = w.contact()
    i, _ = c.overlaps(w.pos)
    return len(i) == 0 and not c.static_overlaps(w.pos).any() and not any(brute_overlaps(w).values())


CLEAN = {"carts": 0, "obstacles": 0, "walls": 0, "border": 0}


class Scans:
    """Counts ``Spawner.scan_spot``'s calls (the lattice scan, the last resort)."""

    def __init__(self, monkeypatch) -> None:
        self.calls = 0
        scan = spawn.Spawner.scan_spot

        def counted(spawner, *args):
            self.calls += 1
            return scan(spawner, *args)

        monkeypatch.setattr(spawn.Spawner, "scan_spot", counted)


# ------------------------------------------------------------------ starts


worlds = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 10**6),
        "width": st.integers(100, 400),
        "height": st.integers(100, 400),
        "n_obstacles": st.integers(0, 60),
        "n_agents": st.integers(1, 70),
        "collision_distance": st.sampled_from([1.0, 2.5, 5.0, 10.0]),
        "agent_size": st.sampled_from([6.0, 10.0, 14.0]),
        "obstacle_radius": st.sampled_from([3.0, 5.0, 9.0]),
        "border_spacing": st.sampled_from([10.0, 20.0, 45.0]),
    }
)
walls_and_depot = st.tuples(
    st.lists(st.tuples(*[st.floats(0.05, 0.95)] * 4), max_size=4),
    st.one_of(st.none(), st.tuples(st.floats(0.2, 0.8), st.floats(0.2, 0.8), st.floats(10, 60))),
)


@settings(max_examples=30, deadline=None)
@given(worlds, walls_and_depot)
def test_no_start_overlaps_anything_under_block(kw, extra):
    walls, depot = extra
    w_, h_ = kw["width"], kw["height"]
    kw["walls"] = tuple((x0 * w_, y0 * h_, x1 * w_, y1 * h_) for x0, y0, x1, y1 in walls)
    kw["depot"] = (depot[0] * w_, depot[1] * h_, depot[2]) if depot else ()
    try:
        cfg = WorldConfig(contact="block", **kw)
        w = World(cfg)
    except ConfigError as e:  # too many for the area: refused in one line, before or while placing
        assert "\n" not in str(e) and "fit" in str(e)
        return
    assert len(w.ids) == cfg.n_agents
    assert brute_overlaps(w) == CLEAN and clean(w)
    assert World(cfg).digest_bytes() == w.digest_bytes()  # the same spots again


@settings(max_examples=25, deadline=None)
@given(worlds)
def test_a_start_that_overlaps_nothing_is_the_one_pass_gives(kw):
    # block only turns down candidates that would overlap: where the paper's world placed every
    # cart clear of everything, a blocking world places them where it did, drawing the same numbers
    try:
        passing = World(WorldConfig(**kw))
    except ConfigError:
        return
    if (
        len(passing.contact().overlaps(passing.pos)[0])
        or passing.contact().static_overlaps(passing.pos).any()
    ):
        return
    blocking = World(WorldConfig(contact="block", **kw))
    assert blocking.digest_bytes() == passing.digest_bytes()
    assert blocking.turns.tolist() == passing.turns.tolist()


def test_the_pinned_worlds_start_alike_under_pass_and_block():
    # tests/run/test_digest_pinned.py's worlds: PINNED_BLOCK's run starts where the paper's does
    for n, obstacles, seed in ((10, 100, 3), (100, 1000, 3)):
        kw = dict(n_agents=n, n_obstacles=obstacles, seed=seed)
        if n == 100:
            kw.update(width=2368, height=1522, distance="surface")
        a, b = World(WorldConfig(**kw)), World(WorldConfig(contact="block", **kw))
        assert a.digest_bytes() == b.digest_bytes() and clean(b)


@pytest.mark.parametrize(
    "kw",
    [
        dict(n_agents=300, n_obstacles=2500, seed=1),  # crowded among obstacles
        dict(n_agents=60, width=200, height=200, n_obstacles=20, seed=1),  # crowded in a small world
        dict(n_agents=150, width=200, height=200, n_obstacles=20, seed=1, collision_distance=2.0),
    ],
)
def test_a_crowded_world_starts_clean_under_block_and_overlapping_under_pass(kw):
    passing, blocking = World(WorldConfig(**kw)), World(WorldConfig(contact="block", **kw))
    assert brute_overlaps(passing) != CLEAN  # the paper's crowded fallback: the last candidate
    assert brute_overlaps(blocking) == CLEAN and clean(blocking)
    assert len(blocking.ids) == kw["n_agents"]


def test_sparse_wall_discs_leave_no_gap_for_a_start():
    # the walls' discs 40 px apart: a spot clear of every disc may still lie on a wall's capsule
    kw = dict(
        width=400,
        height=300,
        n_obstacles=0,
        n_agents=80,
        border_spacing=40.0,
        walls=((50, 50, 350, 50), (50, 100, 350, 250), (200, 20, 200, 280)),
        collision_distance=4.0,
        seed=2,
    )
    assert brute_overlaps(World(WorldConfig(**kw)))["walls"] > 0
    w = World(WorldConfig(contact="block", **kw))
    assert brute_overlaps(w) == CLEAN and clean(w)


def test_when_random_candidates_fail_a_fixed_scan_finds_the_last_spots(monkeypatch):
    scans = Scans(monkeypatch)
    kw = dict(width=200, height=200, n_obstacles=0, seed=1, collision_distance=2.0, contact="block")
    w = World(WorldConfig(n_agents=225, **kw))
    assert scans.calls > 0  # (the world is full enough that 2,000 random candidates all overlapped)
    assert clean(w) and len(w.ids) == 225
    again = World(WorldConfig(n_agents=225, **kw))
    assert again.digest_bytes() == w.digest_bytes()  # deterministic, scan and all


def test_a_world_with_no_room_left_is_one_clear_error():
    kw = dict(width=200, height=200, n_obstacles=0, seed=1, collision_distance=2.0, contact="block")
    with pytest.raises(ConfigError) as e:
        World(WorldConfig(n_agents=300, **kw))
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("no room for another cart under contact = block: ") and " fit in the 200x200" in msg
    fit = int(msg.split(": ")[1].split()[0])
    assert 200 < fit < 300 and clean(World(WorldConfig(n_agents=fit, **kw)))  # that many do fit


def test_the_scan_starts_at_the_depot_and_keeps_clear_of_carts():
    cfg = WorldConfig(n_agents=0, n_obstacles=0, depot=(300.0, 200.0, 30.0), seed=1, contact="block")
    w = World(cfg)
    solid, half = w.contact(), cfg.agent_size / 2
    near = AgentHash(np.zeros((0, 2)), half, 2 * cfg.collision_distance, 2 * solid.r)
    first = w.spawner.scan_spot(solid, near, w.layout)
    assert np.hypot(*(first - (300.0, 200.0))) <= solid.r  # (a lattice a quarter of a cart apart)
    near.add(first)
    second = w.spawner.scan_spot(solid, near, w.layout)
    assert ((second - first) ** 2).sum() >= (2 * solid.r) ** 2  # touching at most
    assert np.hypot(*(second - (300.0, 200.0))) <= 3 * solid.r  # the next nearest


@pytest.mark.parametrize("name", ["hall", "pier", "open"])
@pytest.mark.parametrize("n", [16, 60])
def test_the_scenarios_start_clean_round_their_depots_under_block(name, n):
    fields = load_scenario(shipped_path(name)).world_fields()
    assert fields["contact"] == "block"  # (a scenario's default)
    passing = World(WorldConfig(**{**fields, "contact": "pass"}, n_agents=n, seed=1))
    w = World(WorldConfig(**fields, n_agents=n, seed=1))
    assert brute_overlaps(w) == CLEAN and clean(w)
    x, y, _ = w.config.depot
    reach = w.config.depot_reach()
    assert (np.abs(w.pos - (x, y)) <= reach).all()  # the depot's square, as under pass
    if brute_overlaps(passing) == CLEAN:
        assert passing.digest_bytes() == w.digest_bytes()


@pytest.mark.parametrize("name", ["hall", "pier", "open"])
def test_a_scenario_s_depot_is_crowded_under_pass_but_not_under_block(name):
    # 60 carts round a depot: the paper's fallback (the last candidate) overlaps, block's does not
    fields = load_scenario(shipped_path(name)).world_fields()
    assert brute_overlaps(World(WorldConfig(**{**fields, "contact": "pass"}, n_agents=60, seed=1))) != CLEAN
    assert clean(World(WorldConfig(**fields, n_agents=60, seed=1)))


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0, 300), st.floats(0, 300)), max_size=60),
    st.floats(0, 300),
    st.floats(0, 300),
    st.floats(1, 30),
)
def test_a_larger_hash_cell_changes_no_answer(points, x, y, reach):
    # block hashes the agents in cells a cart's diameter wide at least: the answers "pass" reads
    # (clear at its margin) are the same in any cell at least as wide as the margin's
    pos = np.array(points, dtype=float).reshape(-1, 2)
    a, b = AgentHash(pos, 5.0, 20.0), AgentHash(pos, 5.0, 20.0, reach=25.0 + reach)
    assert a.clear(x, y, 20.0) == b.clear(x, y, 20.0)
    assert len(a) == len(b) == len(pos) and sorted(map(tuple, b.positions().tolist())) == sorted(
        map(tuple, pos.tolist())
    )


# ------------------------------------------------------------------ returning agents


def test_a_returning_cart_whose_start_is_taken_gets_a_free_spot_and_keeps_its_heading():
    cfg = WorldConfig(n_agents=5, n_obstacles=20, seed=4, contact="block")
    w = World(cfg)
    k = w.ids.index(2)
    start, heading = w.start_pos[k].copy(), int(w.start_turns[k])
    w.remove_agent(2)
    w.pos[w.ids.index(3)] = start + (3.0, 0.0)  # cart 3 stands on cart 2's start meanwhile
    w.add_agent(2)
    k = w.ids.index(2)
    assert not np.array_equal(w.pos[k], start) and int(w.turns[k]) == heading
    assert np.array_equal(w.start_pos[k], w.pos[k]) and clean(w) and 2 not in w.departed


def test_a_returning_cart_whose_start_is_free_takes_it_again_under_block():
    w = World(WorldConfig(n_agents=5, n_obstacles=20, seed=4, contact="block"))
    k = w.ids.index(2)
    start = w.start_pos[k].copy()
    w.remove_agent(2)
    w.add_agent(2)
    assert np.array_equal(w.pos[w.ids.index(2)], start)


# ------------------------------------------------------------------ obstacles added at run time


def one_cart_at(x: float, y: float, contact: str = "block", n: int = 1) -> World:
    w = World(WorldConfig(n_agents=n, n_obstacles=0, seed=1, contact=contact))
    w.pos[0] = w.start_pos[0] = (x, y)
    return w


def test_an_obstacle_over_a_cart_is_refused_with_a_clear_message():
    w = one_cart_at(400.0, 300.0, n=3)
    w.pos[1], w.pos[2] = (420.0, 300.0), (100.0, 100.0)
    before, obstacles = w.digest_bytes(), w.n_obstacles
    reply, effect = apply_command(w, {"cmd": "add_obstacle", "x": 412.0, "y": 300.0, "r": 8.0})
    assert reply == {
        "ok": False,
        "error": "obstacle at (412, 300) r=8 would overlap cart 0 at (400.0, 300.0) (and 1 more): "
        "refused (contact = block)",
    }
    assert effect is None and w.digest_bytes() == before and w.n_obstacles == obstacles
    assert getattr(w, "_added_by_command", 0) == 0  # (a refused command counts nothing)
    reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": 410.0, "y": 300.0, "r": 5.0})  # between them
    assert reply["ok"] is True and clean(w) and w._added_by_command == 1


@pytest.mark.parametrize("dx, refused", [(9.999, True), (10.0, False), (30.0, False)])
def test_an_obstacle_touching_a_cart_is_taken_one_overlapping_it_refused(dx, refused):
    w = one_cart_at(400.0, 300.0)
    reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": 400.0 + dx, "y": 300.0, "r": 5.0})
    assert reply["ok"] is not refused
    if refused:
        assert "would overlap cart 0 at (400.0, 300.0): refused (contact = block)" in reply["error"]
    else:
        assert clean(w) and w.n_obstacles == int(w.obs_border.sum()) + 1


def test_an_obstacle_over_a_cart_is_taken_under_pass():
    w = one_cart_at(400.0, 300.0, contact="pass")
    reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": 402.0, "y": 300.0})
    assert reply["ok"] is True and brute_overlaps(w)["obstacles"] == 1


def test_obstacles_added_between_ticks_never_overlap_a_moving_cart():
    w = World(WorldConfig(n_agents=30, n_obstacles=30, seed=5, contact="block"))
    rng = np.random.default_rng(5)
    took = refused = 0
    for t in range(200):
        if t % 2 == 0:
            x, y = (float(v) for v in w.pos[int(rng.integers(len(w.ids)))] + rng.normal(0, 8, 2))
            reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": x, "y": y, "r": 4.0})
            took, refused = took + reply["ok"], refused + (not reply["ok"])
        w.sense()
        w.step({aid: int(rng.integers(0, 3)) for aid in w.ids})
        assert clean(w)
    assert took > 0 and refused > 0


# ------------------------------------------------------------------ resize


def inside(w: World, size, margin: float = 0.0) -> set:
    """The carts whose centres lie ``margin`` or more inside a world of ``size``."""
    x, y = w.pos[:, 0], w.pos[:, 1]
    ok = (x >= margin) & (x <= size[0] - margin) & (y >= margin) & (y <= size[1] - margin)
    ok &= (x < size[0]) & (y < size[1])
    return {aid for aid, k in zip(w.ids, ok.tolist()) if k}


def test_a_resize_moves_the_carts_the_new_border_would_overlap():
    w = World(WorldConfig(n_agents=120, n_obstacles=30, seed=2, contact="block"))
    new = 600.0, 400.0
    clear = inside(w, new, w.config.obstacle_radius + w.config.agent_size / 2)
    banded = inside(w, new) - clear  # inside the new world, but where its border's band would be
    before = {aid: w.pos[k].copy() for k, aid in enumerate(w.ids)}
    reply, _ = apply_command(w, {"cmd": "resize", "w": new[0], "h": new[1]})
    assert reply["ok"] is True
    moved = set(reply["result"]["moved_agents"])
    assert moved == set(w.ids) - clear and banded and banded <= moved  # the band's too, not only the outside
    for k, aid in enumerate(w.ids):
        if aid in moved:
            assert np.array_equal(w.start_pos[k], w.pos[k])  # (its new start)
        else:
            assert np.array_equal(w.pos[k], before[aid])
    assert clean(w) and brute_overlaps(w) == CLEAN


def test_a_resize_with_no_room_for_a_cart_is_refused_and_changes_nothing():
    kw = dict(width=400, height=400, n_obstacles=10, seed=1, collision_distance=2.0, contact="block")
    w = World(WorldConfig(n_agents=200, **kw))
    before, next_id, size = w.digest_bytes(), w.next_obstacle_id, (w.width, w.height)
    reply, _ = apply_command(w, {"cmd": "resize", "w": 150, "h": 150})
    assert reply["ok"] is False and "\n" not in reply["error"]
    assert reply["error"].startswith("resize to 150x150 refused: no spot left for cart ")
    assert reply["error"].endswith(" in all; contact = block)")
    assert w.digest_bytes() == before and w.next_obstacle_id == next_id and (w.width, w.height) == size
    assert clean(w)
    w.sense()
    w.step({aid: 0 for aid in w.ids})  # (and the world steps on, its solid world the old one)
    assert clean(w)


def test_a_resize_under_pass_moves_only_the_carts_outside():
    w = World(WorldConfig(n_agents=120, n_obstacles=30, seed=2))
    new = 600.0, 400.0
    outside = set(w.ids) - inside(w, new)
    reply, _ = apply_command(w, {"cmd": "resize", "w": new[0], "h": new[1]})
    assert set(reply["result"]["moved_agents"]) == outside and outside
