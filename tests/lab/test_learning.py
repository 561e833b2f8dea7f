"""Acceptance: learning is visible with Wait enabled, for both approaches.

The approaches experiment's set-up (20 agents, 200 obstacles, Wait enabled, 300 simulated
seconds, lockstep), each condition on seeds 1..REPEATS: the learners' mean collisions per px
is at most 0.85x the random policy's, with non-overlapping 95% intervals. Deterministic
(lockstep, fixed seeds), so it cannot flake; the committed reproduction (docs/results/) runs
the same conditions with 10 repeats.
"""

import pytest

from fleet.lab.conditions import conditions
from fleet.lab.runs import run_work
from fleet.monitor.stats import summarize

# (its fixture's runs take minutes: the timeout is over 3x their time on a fresh clone,
# docs/performance.md, "The suite on a fresh machine")
pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

REPEATS = 4


@pytest.fixture(scope="module")
def approaches(tmp_path_factory):
    out = tmp_path_factory.mktemp("approaches")
    wanted = {"angle-distance", "cardinal", "random"}
    work = [
        {
            "condition": c,
            "seed": seed,
            "duration": 300.0,
            "transport": "inproc",
            "out": str(out / c.name.replace(" ", "-") / f"seed-{seed}"),
        }
        for c in conditions("approaches")
        if c.name in wanted
        for seed in range(1, REPEATS + 1)
    ]
    results, _ = run_work(work, jobs=2, label="learning")
    return {
        name: summarize([r["summary"]["collisions_per_distance"] for r in results if r["condition"] == name])
        for name in wanted
    }


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_learners_beat_the_random_policy_with_wait_enabled(approaches, approach):
    learned, rnd = approaches[approach], approaches["random"]
    print(
        f"{approach}: {learned['mean']:.4f} [{learned['lo']:.4f}, {learned['hi']:.4f}] against random "
        f"{rnd['mean']:.4f} [{rnd['lo']:.4f}, {rnd['hi']:.4f}]"
    )
    assert learned["mean"] <= 0.85 * rnd["mean"]
    assert learned["hi"] < rnd["lo"]  # the 95% intervals do not overlap
