"""fleet/Baggage-v0: one cart of a baggage scenario, the others the reactive baseline."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the rl extra is not installed")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import fleet.env  # noqa: E402,F401 - registers fleet/Baggage-v0
import fleet.env.baggage  # noqa: E402
from fleet.agent.reactive import ReactiveController  # noqa: E402
from fleet.rules.lookahead import Motion  # noqa: E402
from fleet.wire.errors import ConfigError  # noqa: E402


def test_gymnasium_s_checker_passes():
    check_env(gymnasium.make("fleet/Baggage-v0", carts=4, max_cycles=2000).unwrapped, skip_render_check=False)


def drive(env, steps: int, seed: int = 3):
    """The reactive rule, from the observation alone (its nearest objects and its goal)."""
    rc = ReactiveController(Motion(1.0, 10.0))
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        a = rc.decide([o * 360 for o in obs[0:16:2]], [o * 100 for o in obs[1:16:2]], float(obs[-2]) * 360)
        obs, r, term, trunc, info = env.step(a)
        out.append((a, r, info["delivered"], info["task"]))
        assert not term
        if trunc:
            break
    return out


def test_the_cart_is_told_its_goal_and_paid_for_each_bag_it_delivers():
    env = gymnasium.make("fleet/Baggage-v0", scenario="hall", carts=3)
    steps = drive(env, 6000)
    assert (
        drive(gymnasium.make("fleet/Baggage-v0", scenario="hall", carts=3), 6000) == steps
    )  # same seed, same run
    deliveries = [(r, d) for _, r, d, _ in steps if d]
    assert deliveries and all(r > 5.0 for r, _ in deliveries)  # the delivery reward (10) in that step
    assert {t for *_, t in steps} >= {1, 2}  # it went for a bag and carried it
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs) and 0.0 <= obs[-2] < 1.0


def test_bad_settings_and_actions_are_refused():
    with pytest.raises(ConfigError, match="stations: missing"):  # a scenario file needs stations
        fleet.env.baggage.BaggageEnv(scenario=_no_stations())
    with pytest.raises(ConfigError, match="carts"):
        gymnasium.make("fleet/Baggage-v0", carts=0)
    env = gymnasium.make("fleet/Baggage-v0", carts=2)
    env.reset(seed=1)
    for bad in (7, -1, 3.5, True):
        with pytest.raises(ValueError):
            env.step(bad)


def _no_stations(tmp=[]):  # a scenario file without stations, written once
    import tempfile
    from pathlib import Path

    if not tmp:
        p = Path(tempfile.mkdtemp()) / "bare.toml"
        p.write_text(
            'name = "bare"\n[world]\nsize = [400, 300]\nobstacles = 0\n[depot]\nat = [200, 150]\n'
            "radius = 30\n"
        )
        tmp.append(str(p))
    return tmp[0]


def test_every_cart_of_a_baggage_scenario_as_a_pettingzoo_parallel_env():
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from fleet.env import baggage_parallel_env

    parallel_api_test(baggage_parallel_env(scenario="pier", carts=3, max_cycles=300), num_cycles=300)
    parallel_seed_test(lambda: baggage_parallel_env(scenario="pier", carts=3, max_cycles=200))
    # the reactive baseline drives every cart through the env's API: the carts' delivered bags,
    # summed over the ticks, are the fleet's, and each delivery was rewarded on its tick
    env = baggage_parallel_env(scenario="hall", carts=4, max_cycles=125 * 120)
    obs, infos = env.reset(seed=1)
    drivers = [ReactiveController(Motion(1.0, 10.0), True) for _ in range(4)]
    got = 0
    while env.agents:
        w = env.world
        s, goals = w.look(np.arange(4)), w.goals_of(np.arange(4))
        acts = {
            n: drivers[k].decide(s.bearings[k], s.distances[k], goals[k][0])
            for k, n in enumerate(env.possible_agents)
            if not infos[n]["frozen"]
        }
        obs, rewards, terms, truncs, infos = env.step(acts)
        for n in env.possible_agents:
            got += infos[n]["delivered"]
            if infos[n]["delivered"]:
                assert rewards[n] >= 10.0 * infos[n]["delivered"] - 0.1 - 0.01 * 2.0
        assert all(env.observation_space(n).contains(o) for n, o in obs.items())
    bags = infos["cart_0"]["bags"]
    assert got == bags["delivered"] > 0
    with pytest.raises(ValueError, match="must be an integer in 0-3"):
        env.reset(seed=2)
        env.step({"cart_0": 7})
