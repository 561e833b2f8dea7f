"""fleet.env judged by PettingZoo's and Gymnasium's own checks, and shown to be the same world."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="the rl extra is not installed (pip install 'fleet[rl]')")

import gymnasium  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test  # noqa: E402

import fleet.env  # noqa: E402,F401 - registers fleet/Cart-v0
from fleet.env import env as aec_env  # noqa: E402
from fleet.env import parallel_env  # noqa: E402

SMALL = dict(agents=6, obstacles=40, size="500x400", max_cycles=300)
APPROACHES = ["angle-distance", "cardinal"]


@pytest.mark.parametrize("approach", APPROACHES)
def test_pettingzoo_parallel_api(approach):
    parallel_api_test(parallel_env(approach=approach, **SMALL), num_cycles=300)


@pytest.mark.parametrize("approach", APPROACHES)
def test_pettingzoo_parallel_seed(approach):
    parallel_seed_test(lambda: parallel_env(approach=approach, **SMALL), num_cycles=100)


@pytest.mark.parametrize("approach", APPROACHES)
def test_pettingzoo_aec_api_and_seed(approach):
    api_test(aec_env(approach=approach, **SMALL), num_cycles=100)
    seed_test(lambda: aec_env(approach=approach, **SMALL), num_cycles=50)


@pytest.mark.parametrize("approach", APPROACHES)
def test_pettingzoo_render(approach):
    render_test(lambda render_mode=None: aec_env(approach=approach, render_mode=render_mode, **SMALL))
    e = parallel_env(approach=approach, render_mode="rgb_array", **SMALL)
    e.reset(seed=1)
    img = e.render()
    assert img.shape == (200, 250, 3) and img.dtype == np.uint8 and (img < 250).any()  # something is drawn


@pytest.mark.parametrize("approach", APPROACHES)
def test_gymnasium_check_env(approach):
    e = gymnasium.make("fleet/Cart-v0", approach=approach, **SMALL).unwrapped
    check_env(e, skip_render_check=False)


@pytest.mark.parametrize("form", ["raw", "raw-2d"])
def test_raw_observations_are_the_nearest_objects_in_their_space(form):
    # flat by default (RLlib and most libraries take 1-D boxes), (k, 2) on request
    e = parallel_env(observation=form, k_nearest=4, **SMALL)
    obs, _ = e.reset(seed=3)
    space = e.observation_space("agent_0")
    assert space.shape == ((8,) if form == "raw" else (4, 2))
    for name, o in obs.items():
        assert space.contains(o)
        assert (np.diff(o.reshape(4, 2)[:, 1]) >= 0).all()  # nearest first, padding at 1
    parallel_api_test(e, num_cycles=50)


@pytest.mark.parametrize("bad", [7, -1, "1", 3.7, True, None, 2**70])
def test_an_action_outside_the_action_space_or_an_unknown_agent_is_a_value_error(bad):
    e = parallel_env(**SMALL)
    e.reset(seed=1)
    with pytest.raises(ValueError, match="integer in 0-3"):
        e.step({"agent_0": bad})
    with pytest.raises(ValueError, match="integer in 0-3"):  # (every agent, in order: the array path)
        e.step({a: bad if k == 3 else 0 for k, a in enumerate(e.possible_agents)})
    with pytest.raises(ValueError, match="unknown agent"):
        e.step({"agent_99": 0})
    e.step({"agent_0": np.int64(2), "agent_1": np.array(1)})  # numpy's integers are actions
    c = gymnasium.make("fleet/Cart-v0", **{k: v for k, v in SMALL.items() if k != "max_cycles"})
    c.reset(seed=1)
    with pytest.raises(ValueError, match="integer in 0-3"):
        c.step(bad)


def test_infos_hold_plain_numbers_that_the_cyclic_collector_does_not_track():
    # a thousand new info dicts a tick cost a step 5-17% in collections while each held the
    # totals dict (docs/performance.md); the episode's totals are env.totals
    import gc

    from fleet.env.parallel import INFO_KEYS

    e = parallel_env(**SMALL)
    e.reset(seed=2)
    for _ in range(20):
        _, _, _, _, infos = e.step({a: 1 for a in e.agents})
    assert all(tuple(i) == INFO_KEYS for i in infos.values())
    assert all(type(v) in (bool, int, float) for i in infos.values() for v in i.values())
    assert not any(gc.is_tracked(i) for i in infos.values())
    with_scan = parallel_env(scan_in_info=True, **SMALL)  # (the scans' lists: tracked, opt-in)
    _, infos = with_scan.reset(seed=2)
    assert all(gc.is_tracked(i) and "scan" in i for i in infos.values())


def test_rewards_are_scaled_to_about_one_and_infos_count_each_cart():
    paper = parallel_env(reward_scale=1.0, **SMALL)
    scaled = parallel_env(**SMALL)  # 1 / sensor range for angle-distance
    paper.reset(seed=4)
    scaled.reset(seed=4)
    acts = {a: 0 for a in paper.possible_agents}
    seen = []
    for _ in range(200):
        _, r1, _, _, inf1 = paper.step(acts)
        _, r2, _, _, inf2 = scaled.step(acts)
        assert all(abs(r2[a] - r1[a] / 100.0) < 1e-12 for a in r1)
        assert all(-0.1 - 1e-9 <= v <= 1.0 + 1e-9 for v in r2.values())
        seen.append(inf2)
    last = seen[-1]
    assert sum(i["collisions"] for i in last.values()) == scaled.totals["collisions"]
    assert sum(i["leaves"] for i in last.values()) == scaled.totals["leaves"]
    assert abs(sum(i["distance"] for i in last.values()) - scaled.totals["distance"]) < 1e-6
    assert sum(sum(i[a]["collided"] for a in i) for i in seen) == scaled.totals["collisions"]
    card = parallel_env(approach="cardinal", **SMALL)
    card.reset(seed=4)
    _, r, _, _, _ = card.step(acts)
    assert max(r.values()) <= 1.0 and card.reward_scale == 0.2


def test_a_cart_s_reward_counts_every_tick_of_its_step_so_waiting_is_not_a_cheaper_return():
    # round three's PPO found a return 3.4x random's by avoiding Wait: one reward a decision made
    # fewer decisions (Waits) cost return; now a step's reward sums the ticks it spans
    env = gymnasium.make("fleet/Cart-v0", **{k: v for k, v in SMALL.items() if k != "max_cycles"})
    assert env.spec.max_episode_steps == 3000
    env.reset(seed=2)
    _, r_wait, _, _, info = env.step(3)
    assert info["ticks"] == env.unwrapped.par.config.wait_ticks == 10 and r_wait > 0  # the Wait's ticks
    _, r_go, _, _, info = env.step(0)
    assert info["ticks"] == 1
    assert 5 < r_wait / r_go < 20  # about the ticks' ratio, not 1
    cart = env.unwrapped
    assert set(cart.totals) == {"collisions", "leaves", "distance"} and cart.totals["distance"] > 0


def test_the_wait_freezes_an_agent_who_stays_in_agents():
    e = parallel_env(**SMALL)
    e.reset(seed=2)
    _, _, _, _, infos = e.step({a: 3 for a in e.agents})  # everyone waits
    assert len(e.agents) == 6 and all(i["frozen"] for i in infos.values())
    for _ in range(9):
        _, _, _, _, infos = e.step({a: 1 for a in e.agents})  # ignored while frozen
    assert not any(i["frozen"] for i in infos.values())


@pytest.mark.parametrize("approach", APPROACHES)
def test_the_paper_s_sarsa_through_the_parallel_env_is_fleet_run_s_run(tmp_path, approach):
    # the same seed and options: the same digest as `fleet run --transport inproc --clock lockstep`
    from fleet.agent.learner import build_learner
    from fleet.monitor.summary import run_digest
    from fleet.run.inproc import run_inproc
    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.spec import RunSpec
    from fleet.wire.world_config import WorldConfig

    spec = RunSpec(
        world=WorldConfig(n_agents=8, n_obstacles=80, seed=9),
        learner=LearnerConfig(approach=approach),
        duration=8.0,
        clock="lockstep",
        transport="inproc",
        out=tmp_path / "run",
    )
    summary = run_inproc(spec, progress=False)
    want = summary["digest"]
    e = parallel_env(
        approach=approach, agents=8, obstacles=80, max_cycles=spec.total_ticks, scan_in_info=True
    )
    obs, infos = e.reset(seed=9)
    learners = {a: build_learner(e.world.config.to_dict(), spec.learner, int(a[6:])) for a in e.agents}
    while e.agents:
        actions = {a: learners[a].step(*infos[a]["scan"]).action for a in e.agents if not infos[a]["frozen"]}
        obs, rewards, terms, truncs, infos = e.step(actions)
    got = run_digest(e.world.digest_bytes(), {int(a[6:]): lr.q.digest() for a, lr in learners.items()})
    assert got == want
    # and the env's ground truth counts what the run's summary counts
    assert (e.totals["collisions"], e.totals["leaves"]) == (summary["collisions"], summary["leaves"])
    assert e.totals["collisions"] > 0
    assert e.collisions_per_distance() == pytest.approx(summary["collisions_per_distance"], abs=1e-6)


@pytest.mark.parametrize("approach", APPROACHES)
def test_cart_v0_s_other_carts_are_the_same_learners_batched(approach):
    # 40 carts: the 39 others are stepped with numpy from BATCH_MIN on, bit for bit the scalar ones
    from fleet.env.cart import CartEnv

    runs = []
    for batch in ("off", "auto"):
        e = CartEnv(approach=approach, agents=40, obstacles=200, batch=batch)
        obs, _ = e.reset(seed=5)
        assert e._learners.name == ("scalar" if batch == "off" else "batch (numpy)")
        seq = [int(obs)]
        for t in range(300):
            obs, r, _, _, _ = e.step(t % 4 if t % 7 else 0)
            seq += [int(obs), r]
        runs.append((seq, e.par.totals, e.par.world.digest_bytes()))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("observation", ["state", "raw", "raw-2d"])
def test_the_array_api_gives_the_dict_api_s_numbers(observation):
    # step_arrays (one action per agent in possible_agents' order, arrays back) against step
    # (PettingZoo's dicts) on two envs of one seed, with the same random actions, to the end
    kw = dict(agents=12, obstacles=120, max_cycles=60, observation=observation)
    a, b = parallel_env(**kw), parallel_env(**kw)
    a.reset(seed=4)
    b.reset(seed=4)
    rng = np.random.default_rng(4)
    for t in range(60):
        acts = rng.integers(0, 4, 12)
        obs, rew, terms, truncs, _ = a.step(dict(zip(a.possible_agents, acts.tolist())))
        o, r, te, tr, totals = b.step_arrays(acts)
        assert np.array_equal(np.stack([obs[n] for n in a.possible_agents]), o)
        assert [rew[n] for n in a.possible_agents] == r.tolist()
        assert [terms[n] for n in a.possible_agents] == te.tolist() and [
            truncs[n] for n in a.possible_agents
        ] == tr.tolist()
        assert totals == a.totals
    assert tr.all() and a.agents == b.agents == []
    c = parallel_env(agents=3, obstacles=20)
    c.reset(seed=1)
    for bad in ([0, 1], [0, 1, 4], [0, -1, 2], [0.0, 1.0, 2.0], [[0, 1, 2]]):
        with pytest.raises(ValueError, match="actions must be 3 integers in 0-3"):
            c.step_arrays(bad)


@pytest.mark.parametrize("approach", APPROACHES)
def test_the_compiled_path_gives_the_numpy_path_s_every_number(approach):
    # the compiled scan, states and rewards (world/kernel.py, the fast extra) against numpy's, on a
    # fleet large enough for the pairs scan, waiting carts among them: the same observations,
    # rewards and infos, each info's keys in their order, the states numpy int64 scalars
    from fleet.env.parallel import INFO_KEYS
    from fleet.rules import compiled

    if not compiled.AVAILABLE:
        pytest.skip("numba is not installed (pip install 'fleet[fast]')")
    kw = dict(approach=approach, agents=100, obstacles=1000, size="2400x1550", max_cycles=40)
    runs = []
    for on in (True, False):
        compiled.use(on)
        try:
            e = parallel_env(**kw)
            out = [e.reset(seed=3)]
            rng = np.random.default_rng(3)
            while e.agents:
                out.append(e.step(dict(zip(e.agents, rng.integers(0, 4, len(e.agents)).tolist()))))
        finally:
            compiled.use(False)
        runs.append(out)
    fast, slow = runs
    assert len(fast) == len(slow) == 41 and fast == slow
    obs, _, _, _, infos = slow[-1]
    assert all(type(o) is np.int64 for o in obs.values())
    assert all(tuple(i) == INFO_KEYS for i in infos.values())
    assert sum(i["frozen"] for i in infos.values()) > 0 and len(set(obs.values())) > 5
