"""examples/waypoint_learner.py, the experiment toward issue 48's goal learners: it loads as a
plug-in and, learning from empty tables on the ladder's first rung (L0, a lane), delivers most
of what the reactive controller does in the same run."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def delivered(tmp_path, name, *args):
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "run", "--scenario", "lane", "--duration", "120", "--transport"]
        + ["inproc", "--clock", "lockstep", "--no-progress", "--json", "--out", str(tmp_path / name), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(EXAMPLES)},
    )
    assert r.returncode == 0, r.stderr[-1000:]
    return json.loads(r.stdout)["bags"]["delivered"]


@pytest.mark.process
def test_the_waypoint_learner_delivers_on_the_lane(tmp_path):
    learned = delivered(
        tmp_path, "wp", "--goal", "--delivery-reward", "10", "--learner", "waypoint_learner:WaypointLearner"
    )
    reactive = delivered(tmp_path, "reactive")
    assert reactive > 10 and learned >= 0.8 * reactive, (learned, reactive)
