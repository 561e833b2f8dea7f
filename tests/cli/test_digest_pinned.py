"""The same seed gives the same run, release after release: one digest pinned per approach.

A change of these figures is a change of the simulation (world, learners or their
arithmetic), never of its plumbing: a refactoring must leave them as they are. The Zenoh
transport gives the same digests (tests/integration/test_fleet.py pins them there too).
"""

import pytest

from fleet.cli.inproc import run_inproc
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

#: 10 agents, 100 obstacles, 10 simulated seconds, seed 3, lockstep (centre-to-centre distances).
PINNED = {
    "angle-distance": ("10f9b4037f4419f280aec7b2fb3c85f2bc2a6f5e42633097c0eeb2f157e6d1fd", 361),
    "cardinal": ("028345b1f8c27cc17a12e2a07c83744cbcf0bb8649e9483d7a78b93c6e76ebe8", 50),
}
PINNED_ARGS = ["--agents", "10", "--obstacles", "100", "--duration", "10", "--seed", "3", "--clock", "lockstep"]


def pinned_spec(approach: str, out) -> RunSpec:
    return RunSpec(world=WorldConfig(n_agents=10, n_obstacles=100, seed=3), learner=LearnerConfig(approach=approach),
                   duration=10.0, clock="lockstep", transport="inproc", out=out)


@pytest.mark.parametrize("approach", sorted(PINNED))
def test_the_pinned_digest(tmp_path, approach):
    s = run_inproc(pinned_spec(approach, tmp_path / approach), progress=False)
    assert (s["digest"], s["collisions"]) == PINNED[approach]


#: A fleet past AGENT_GRID_MIN and BATCH_MIN (the pairs scan, the agents' grid, the batch
#: learners): 100 agents, 1,000 obstacles, 2368 x 1522 px, surface distances, seed 3, 4 s.
PINNED_LARGE = ("9d19e001900753bd7ebe7e285a09ede2f85a7de13eb5e2871ed2e7d9a56f0f71", 7879)


def test_the_pinned_digest_of_a_large_fleet(tmp_path):
    spec = RunSpec(world=WorldConfig(n_agents=100, n_obstacles=1000, width=2368, height=1522, seed=3,
                                     distance="surface"),
                   duration=4.0, clock="lockstep", transport="inproc", out=tmp_path / "large")
    s = run_inproc(spec, progress=False)
    assert (s["digest"], s["collisions"]) == PINNED_LARGE
