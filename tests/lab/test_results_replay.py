"""docs/results replays from HEAD: one committed run of each of the paper's experiments and one
of the congestion study, run again with its seed and duration, gives the digest its runs.csv
holds (scripts/replay_results.py replays all of them)."""

from pathlib import Path

import pytest

from fleet.lab.runs import replay_rows

pytestmark = [pytest.mark.slow, pytest.mark.process]

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"


def test_one_committed_run_of_each_experiment_replays(tmp_path):
    rows = replay_rows(RESULTS, per_experiment=1, jobs=2, work_dir=tmp_path / "paper")
    rows += replay_rows(RESULTS / "congestion", per_experiment=1, jobs=1, work_dir=tmp_path / "congestion")
    assert {r["experiment"] for r in rows} == {"border", "area", "approaches", "sensitivity", "congestion"}
    assert [r for r in rows if not r["match"]] == []


def test_one_committed_throughput_run_of_each_scenario_and_a_trained_learner_replays(tmp_path):
    # the throughput experiment's results: the quickest run of each scenario that no learner
    # drives, and the quickest learner run where there is one (its warm-up run again first: the
    # same seed, the same tables), in one pool
    from fleet.lab.conditions import condition_of, learns

    def group(r):
        return (
            "learner"
            if learns(condition_of(r["experiment"], r["condition"]))
            else r["condition"].split(" ", 1)[0]
        )

    rows = replay_rows(
        RESULTS / "throughput", per_experiment=1, jobs=2, work_dir=tmp_path / "throughput", group=group
    )
    import csv

    with open(RESULTS / "throughput" / "runs.csv") as f:  # (a run of --designs reactive has no learner)
        learned = any(group(r) == "learner" for r in csv.DictReader(f))
    assert sorted(map(group, rows)) == sorted(["hall", "open", "pier"] + ["learner"] * learned)
    assert [r for r in rows if not r["match"]] == []
