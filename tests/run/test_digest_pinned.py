"""The same seed gives the same run, release after release and machine after machine: one
digest pinned per approach.

A change of these figures is a change of the simulation (world, learners or their
arithmetic), never of its plumbing: a refactoring must leave them as they are. The Zenoh
transport gives the same digests (tests/integration/test_fleet.py pins them there too), and
so do the other numpy releases and numpy's baseline kernels (tests/portable/).
"""

import dataclasses

import pytest

from fleet.run.inproc import run_inproc
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

#: 10 agents, 100 obstacles, 10 simulated seconds, seed 3, lockstep (centre-to-centre distances).
PINNED = {
    "angle-distance": ("2dc9dc861731beaf18432d14c1e7e15bb6415e9c080540c4cf136ef93553bcad", 376),
    "cardinal": ("cfa409b2540286b8b29761d4b782e481fbfd035b4f8cbb7a24143071741ee4d2", 0),
}
PINNED_ARGS = [
    "--agents",
    "10",
    "--obstacles",
    "100",
    "--duration",
    "10",
    "--seed",
    "3",
    "--clock",
    "lockstep",
]


def pinned_spec(approach: str, out) -> RunSpec:
    return RunSpec(
        world=WorldConfig(n_agents=10, n_obstacles=100, seed=3),
        learner=LearnerConfig(approach=approach),
        duration=10.0,
        clock="lockstep",
        transport="inproc",
        out=out,
    )


@pytest.mark.parametrize("approach", sorted(PINNED))
def test_the_pinned_digest(tmp_path, approach):
    s = run_inproc(pinned_spec(approach, tmp_path / approach), progress=False)
    assert (s["digest"], s["collisions"]) == PINNED[approach]


#: A fleet past AGENT_GRID_MIN and BATCH_MIN (the pairs scan, the agents' grid, the batch
#: learners): 100 agents, 1,000 obstacles, 2368 x 1522 px, surface distances, seed 3, 4 s.
PINNED_LARGE = ("6eab54a57f305b510e11dc251538967e607eff3ed11f98089d29200908db8311", 6680)


def large_spec(out) -> RunSpec:
    return RunSpec(
        world=WorldConfig(
            n_agents=100, n_obstacles=1000, width=2368, height=1522, seed=3, distance="surface"
        ),
        duration=4.0,
        clock="lockstep",
        transport="inproc",
        out=out,
    )


def test_the_pinned_digest_of_a_large_fleet(tmp_path):
    s = run_inproc(large_spec(tmp_path / "large"), progress=False)
    assert (s["digest"], s["collisions"]) == PINNED_LARGE


#: ``contact = "block"`` (issue 47): the pinned world above with carts that cannot pass through
#: anything; none comes within collision_distance of an obstacle's centre (a cart's radius and an
#: obstacle's make 10 px), so no collision is counted. tests/integration/test_fleet.py pins the
#: same digest over Zenoh.
PINNED_BLOCK = ("c97b657df77f53a16c6e4438f47c1ae19f0ccccd0ef29f9d9ca0d0b37cfd119d", 0)


def test_the_pinned_digest_of_a_blocking_world(tmp_path):
    world = WorldConfig(n_agents=10, n_obstacles=100, seed=3, contact="block")
    spec = dataclasses.replace(pinned_spec("angle-distance", tmp_path / "block"), world=world)
    s = run_inproc(spec, progress=False)
    assert (s["digest"], s["collisions"]) == PINNED_BLOCK
    assert s["leaves"] == 0 and s["contacts"] > 0  # (the carts met things: their bumpers are in the digest)
