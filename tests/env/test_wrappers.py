"""fleet's envs inside the ecosystem's wrappers: Gymnasium's RecordVideo (moviepy, the rl
extra) and RLlib's ParallelPettingZooEnv (skipped without ray)."""

import pytest

pytest.importorskip("pettingzoo", reason="the rl extra is not installed (pip install 'fleet[rl]')")

import gymnasium  # noqa: E402

import fleet.env  # noqa: E402,F401 - registers fleet/Cart-v0
from fleet.env import parallel_env  # noqa: E402

SMALL = dict(agents=4, obstacles=20, size="400x300")


def test_gymnasium_s_record_video_records_a_cart(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (the rl extra)")
    env = gymnasium.make("fleet/Cart-v0", render_mode="rgb_array", max_episode_steps=30, **SMALL)
    env = gymnasium.wrappers.RecordVideo(
        env, str(tmp_path), episode_trigger=lambda k: True, disable_logger=True
    )
    env.reset(seed=1)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_rllib_s_parallel_pettingzoo_wrapper_takes_the_flat_raw_observation():
    pytest.importorskip("ray.rllib", reason="RLlib is not installed (pip install 'ray[rllib]')")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    env = ParallelPettingZooEnv(parallel_env(observation="raw", max_cycles=20, **SMALL))
    obs, _ = env.reset(seed=1)
    assert set(obs) == {f"agent_{i}" for i in range(4)} and obs["agent_0"].shape == (16,)
    obs, rewards, terms, truncs, _ = env.step({a: 0 for a in obs})
    assert set(rewards) == set(obs)
