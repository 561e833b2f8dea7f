"""``contact = "block"`` in the world (issue 47, first part): carts that cannot pass through
obstacles, walls, the border or one another, as fleet.world.contact settles each tick."""

import numpy as np
import pytest

from fleet.wire.errors import ConfigError
from fleet.wire.scenario import load_scenario, shipped_path
from fleet.wire.world_config import WorldConfig
from fleet.world.sim import World


def worst_overlaps(w: World) -> tuple[float, float]:
    """The deepest overlap (px) between two carts, and between a cart and an obstacle disc."""
    p, r = w.pos, w.config.agent_size / 2
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    carts = 2 * r - float(np.sqrt(d2.min())) if len(p) > 1 else -np.inf
    free = ~w.obs_border
    od = np.sqrt(((p[:, None, :] - w.obs_xy[free][None, :, :]) ** 2).sum(-1)) - w.obs_r[free][None, :]
    return carts, r - float(od.min()) if od.size else -np.inf


def random_walk(w: World, ticks: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    seen = {"blocked": 0, "left": 0, "moved": 0, "carts": -np.inf, "obstacles": -np.inf}
    for _ in range(ticks):
        s = w.sense()
        ev = w.step({aid: int(rng.integers(0, 3)) for aid in s.ids})
        seen["blocked"] += len(ev.blocked)
        seen["left"] += len(ev.left)
        seen["moved"] += len(ev.moved)
        assert not set(ev.blocked) & set(ev.moved)  # a blocked cart did not move
        c, o = worst_overlaps(w)
        seen["carts"], seen["obstacles"] = max(seen["carts"], c), max(seen["obstacles"], o)
    return seen


def test_in_a_crowd_no_cart_passes_through_another_an_obstacle_or_the_border():
    w = World(WorldConfig(n_agents=60, n_obstacles=250, seed=3, contact="block"))
    seen = random_walk(w, 600)
    assert seen["carts"] <= 1e-9 and seen["obstacles"] <= 1e-9
    assert seen["left"] == 0  # the border is solid
    assert seen["blocked"] > 0 and seen["moved"] > 0  # both happened: the check saw contact


def test_the_same_walk_passes_through_under_pass():
    # the control: the paper's world lets the same crowd overlap and leave
    w = World(WorldConfig(n_agents=60, n_obstacles=250, seed=3))
    seen = random_walk(w, 600)
    assert seen["carts"] > 1e-9 or seen["obstacles"] > 1e-9
    assert seen["blocked"] == 0


def test_a_scenario_s_walls_hold_carts_under_block():
    sc = load_scenario(shipped_path("hall"))
    cfg = WorldConfig(
        width=sc.width,
        height=sc.height,
        n_obstacles=0,
        n_agents=16,
        walls=sc.walls,
        depot=sc.depot,
        seed=1,
        contact="block",
    )
    w = World(cfg)
    random_walk(w, 400, seed=1)
    walls = np.array(cfg.walls, dtype=np.float64).reshape(-1, 4)
    a, b, p = walls[:, None, :2], walls[:, None, 2:], w.pos[None, :, :]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    gap = np.sqrt((((a + t[..., None] * ab) - p) ** 2).sum(-1)).min()
    assert gap >= cfg.obstacle_radius + cfg.agent_size / 2 - 1e-9


def test_the_solid_world_follows_the_obstacles():
    w = World(WorldConfig(n_agents=4, n_obstacles=10, seed=2, contact="block"))
    first = w.contact()
    assert w.contact() is first  # made once
    w.remove_obstacle(int(w.obs_id[~w.obs_border][0]))
    again = w.contact()
    assert again is not first and again.n_obstacles == first.n_obstacles - 1


@pytest.mark.parametrize(
    "bad, says",
    [
        ({"contact": "soft"}, "contact must be one of"),
        ({"contact": "block", "speed": 10.0}, "shorter than a cart"),
        ({"contact": "block", "border": False}, "needs the border"),
    ],
)
def test_a_bad_contact_configuration_is_one_clear_error(bad, says):
    with pytest.raises(ConfigError, match=says):
        WorldConfig(**bad)


def test_a_blocked_cart_s_next_scan_says_so_once_and_its_learner_hears_it():
    """Item 4: a cart whose move was cancelled is bumped: its next scan's flag (FLAG_BUMPED in
    ``sense``/``hsense``), read once; the learner then gets the contact reward."""
    from fleet.agent.carry import ScalarStepper
    from fleet.agent.learner import SarsaLearner
    from fleet.rules.lookahead import Motion
    from fleet.wire.learner_config import LearnerConfig

    w = World(WorldConfig(n_agents=40, n_obstacles=250, seed=3, contact="block"))
    pas = World(WorldConfig(n_agents=40, n_obstacles=250, seed=3))
    assert pas.sense().bumps is None  # the paper's world has no bumpers
    rng = np.random.default_rng(1)
    learners = {
        aid: SarsaLearner(LearnerConfig(exploration=0.0), Motion(1.0, 10.0), __import__("random").Random(aid))
        for aid in w.ids
    }
    stepper, heard, last = ScalarStepper(learners), 0, set()
    for _ in range(400):
        s = w.sense()
        assert s.bumps is not None and len(s.bumps) == len(s.ids)
        assert {a for a, b in zip(s.ids, s.bumps) if b} == last & set(s.ids)
        assert not any(w.sense().bumps)  # (a second scan of the same tick: read and cleared)
        heard += sum(s.bumps)
        stepper.step(s.ids, s.counts, s.flat_b, s.flat_d, bumps=s.bumps)
        last = set(w.step({aid: int(rng.integers(0, 3)) for aid in s.ids}).blocked)
    assert heard > 0
    # the learners that were bumped hold the contact reward in the entries of their bumped moves
    assert min(min(lr.q.q) for lr in learners.values()) <= -10.0 * 1.0 + 1e-9
