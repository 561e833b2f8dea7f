"""examples/q_learning_parallel_env.py runs from a checkout and prints its three figures."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "q_learning_parallel_env.py"


def test_the_q_learning_example_prints_collisions_per_px_beside_sarsa():
    r = subprocess.run(
        [sys.executable, str(EXAMPLE), "--seconds", "4", "--agents", "6", "--obstacles", "60", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    names = ("q-learning (numpy, via ParallelEnv)", "sarsa (the paper's, via ParallelEnv)", "random policy")
    # (a figure may be 0: 6 agents for 4 s need not collide)
    assert (
        out["agents"] == 6
        and out["seconds"] == 4.0
        and all(math.isfinite(out[n]) and out[n] >= 0 for n in names)
    )


def test_the_example_refuses_bad_arguments_in_one_line():
    r = subprocess.run(
        [sys.executable, str(EXAMPLE), "--seconds", "-1"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--seconds" in r.stderr.strip().splitlines()[-1]


PPO = EXAMPLE.parent / "ppo_cart.py"


@pytest.mark.slow
def test_the_ppo_example_trains_and_compares_with_random():
    pytest.importorskip(
        "stable_baselines3", reason="the train extra is not installed (pip install 'fleet[train]')"
    )
    r = subprocess.run(
        [
            sys.executable,
            str(PPO),
            "--steps",
            "256",
            "--eval-episodes",
            "1",
            "--episode-steps",
            "100",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["wait"] is False
    for side in ("ppo", "random"):
        (ep,) = out[side]["episodes"]
        # without Wait a cart always moves, so its collisions per px are defined
        assert ep["decisions"] == 100 and ep["distance"] > 0 and math.isfinite(out[side]["collisions_per_px"])


def test_the_ppo_example_says_what_it_needs_or_refuses_bad_arguments():
    r = subprocess.run([sys.executable, str(PPO), "--steps", "0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--steps" in r.stderr.strip().splitlines()[-1]
