"""fleet/Baggage-v0: one cart of a baggage scenario, the others the reactive baseline."""

import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the rl extra is not installed")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import fleet.env  # noqa: E402,F401 - registers fleet/Baggage-v0
import fleet.env.baggage  # noqa: E402
from fleet.agent.encoders import Motion  # noqa: E402
from fleet.agent.goals import ReactiveController  # noqa: E402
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
    assert drive(gymnasium.make("fleet/Baggage-v0", scenario="hall", carts=3), 6000) == steps  # same seed, same run
    deliveries = [(r, d) for _, r, d, _ in steps if d]
    assert deliveries and all(r > 5.0 for r, _ in deliveries)   # the delivery reward (10) in that step
    assert {t for *_, t in steps} >= {1, 2}                    # it went for a bag and carried it
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs) and 0.0 <= obs[-2] < 1.0


def test_bad_settings_and_actions_are_refused():
    with pytest.raises(ConfigError, match="stations: missing"):   # a scenario file needs stations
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
        p.write_text('name = "bare"\n[world]\nsize = [400, 300]\nobstacles = 0\n[depot]\nat = [200, 150]\n'
                     'radius = 30\n')
        tmp.append(str(p))
    return tmp[0]
