"""Acceptance: learning is visible. Over 300 simulated seconds with a fixed seed, a learning
fleet collides less per pixel travelled than the same fleet acting at random (r = 1.0).

Deterministic (lockstep, fixed seed), so the margins below cannot flake. With r = 1 the
policy never reads Q, so the random fleet is the same for both approaches and runs once.
"""

import csv

import pytest

from agent.learner import LearnerConfig
from cli.inproc import run_inproc
from world.config import WorldConfig
from world.spec import RunSpec

pytestmark = pytest.mark.slow


def run(tmp_path, approach, exploration):
    s = RunSpec(world=WorldConfig(seed=1), learner=LearnerConfig(approach=approach, exploration=exploration),
                duration=300, clock="lockstep", transport="inproc", out=tmp_path / f"{approach}-{exploration}")
    summary = run_inproc(s, progress=False)
    rows = list(csv.DictReader((s.out_dir / "series.csv").open()))[-60:]
    last = sum(int(r["collisions"]) for r in rows) / sum(float(r["distance"]) for r in rows)
    return summary["collisions_per_distance"], last


@pytest.fixture(scope="module")
def random_fleet(tmp_path_factory):
    return run(tmp_path_factory.mktemp("random"), "angle-distance", 1.0)


def test_cardinal_learns(tmp_path, random_fleet):
    whole, last = run(tmp_path, "cardinal", 0.038)
    print(f"cardinal: {whole:.3f} (last minute {last:.3f}) vs random {random_fleet[0]:.3f} ({random_fleet[1]:.3f})")
    assert whole < 0.5 * random_fleet[0]
    assert last < 0.5 * random_fleet[1]


def test_angle_distance_learns(tmp_path, random_fleet):
    whole, last = run(tmp_path, "angle-distance", 0.038)
    print(f"angle-distance: {whole:.3f} (last minute {last:.3f}) vs random {random_fleet[0]:.3f} ({random_fleet[1]:.3f})")
    # It learns slowly: over the whole run it is a little better than random, in the last
    # minute clearly (measured: 0.258 vs 0.274 overall, 0.178 vs 0.273 in the last minute).
    assert whole < random_fleet[0]
    assert last < 0.75 * random_fleet[1]
