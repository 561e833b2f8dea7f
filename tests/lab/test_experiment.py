"""`fleet experiment`: a tiny version of every experiment writes every file and figure."""

import csv
import json
import os
import subprocess
import sys

import pytest

from fleet.lab.conditions import Condition, conditions

# (the timeout over 3x the longest test's time on a fresh clone: docs/performance.md, "The
# suite on a fresh machine")
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def test_tiny_experiments_write_everything(tmp_path):
    out = tmp_path / "exp"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet",
            "experiment",
            "all",
            "--repeats",
            "2",
            "--duration",
            "3",
            "--jobs",
            "2",
            "--out",
            str(out),
            "--json",
            "--record",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    fig = json.loads(r.stdout)
    assert set(fig["border"]) >= {"leaves_with_border", "leaves_without_border"}
    assert set(fig["area"]["collisions"]) == {"100", "55", "23.4"}
    assert set(fig["approaches"]) >= {"angle-distance", "cardinal", "cardinal geometric", "random", "memory"}
    assert fig["approaches"]["memory"]["cardinal"]["agent_max"] > 0  # a real Zenoh fleet measured it
    assert fig["approaches"]["memory"]["angle-distance q-learning"]["agent_max"] > 0
    # the second and third learners, each beside SARSA on the same seeds
    assert set(fig["approaches"]["ratio_to_sarsa"]) == {
        "angle-distance q-learning",
        "cardinal q-learning",
        "angle-distance expected-sarsa",
        "cardinal expected-sarsa",
    }
    assert all(v["n"] == 2 for v in fig["approaches"]["ratio_to_sarsa"].values())
    for name in (
        "runs.csv",
        "report.md",
        "figures.json",
        "series_border.csv",
        "series_area.csv",
        "series_approaches.csv",
        "border_leaves.png",
        "area_collisions.png",
        "approaches_cpd.png",
        "learning_curves.png",
    ):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "runs.csv").open()))
    n_conditions = sum(len(conditions(e)) for e in ("border", "area", "approaches", "sensitivity"))
    assert len(rows) == 2 * n_conditions
    # a configuration two experiments list runs once: the sensitivity experiment's defaults are
    # the approaches experiment's runs (the same figures, a copy of their run directory)
    by = {(r["experiment"], r["condition"], r["seed"]): r for r in rows}
    for name in ("angle-distance", "cardinal", "random"):
        a, b = by[("approaches", name, "1")], by[("sensitivity", name, "1")]
        assert a["collisions"] == b["collisions"] and a["wall_seconds"] == b["wall_seconds"]
        assert (out / "runs" / "sensitivity" / name.replace(" ", "-") / "seed-1" / "summary.json").exists()
    assert "sensitivity_cpd.png" in {p.name for p in out.iterdir()}
    assert fig["diagnostics"]["steps"] > 0 and 0 <= fig["diagnostics"]["same_reward"]["cardinal"] <= 1
    assert fig["approaches"]["negative_rewards"]["angle-distance"]["mean"] >= 0
    assert set(fig["sensitivity"]["angle-distance"]) >= {
        "default",
        "surface",
        "ties turn-left",
        "respawn keep",
    }
    assert {r["seed"] for r in rows} == {"1", "2"}
    report = (out / "report.md").read_text()
    for heading in (
        "## Border",
        "## Area",
        "## The two approaches",
        "## Other learners",
        "## Sensitivity",
        "## Why figures differ",
    ):
        assert heading in report
    assert "0.337" in report and "154.4" in report and "+228%" in report
    assert "ticks/s" not in r.stdout  # stdout is only the JSON
    # --record: every run can be watched again
    from fleet.recording import open_recording

    rec = open_recording(out / "runs" / "approaches" / "cardinal-q-learning" / "seed-2")
    assert not rec.warnings and rec.last_tick == 375 and rec.summary["ticks"] == 375


def test_paper_configurations():
    border = {c.name: c for c in conditions("border")}
    assert border["border"].world["border"] is True and border["no-border"].world["border"] is False
    assert all(c.world["wait_enabled"] is False and c.world["n_agents"] == 25 for c in border.values())
    area = {c.name: c for c in conditions("area")}
    assert (area["55"].world["width"], area["55"].world["height"]) == (884.0, 561.0)
    assert (area["23.4"].world["width"], area["23.4"].world["height"]) == (584.0, 361.0)
    ap = {c.name: c for c in conditions("approaches")}
    assert ap["cardinal"].world == {"n_agents": 20, "n_obstacles": 200, "wait_enabled": True}
    assert ap["random"].learner["exploration"] == 1.0
    assert ap["cardinal q-learning"].learner == {"approach": "cardinal", "learner": "q-learning"}
    assert ap["angle-distance expected-sarsa"].world == ap["angle-distance"].world
    # section 3.1's other Wait duration: 1250 ms at 125 ticks per second
    assert (
        ap["angle-distance wait-156"].world["wait_ticks"] == 156 == ap["random wait-156"].world["wait_ticks"]
    )
    sens = {c.name: c for c in conditions("sensitivity")}
    assert sens["angle-distance"] == Condition(
        "sensitivity", "angle-distance", ap["angle-distance"].world, ap["angle-distance"].learner
    )
    assert sens["cardinal surface"].world["distance"] == "surface"
    assert sens["angle-distance ties turn-left"].learner["ties"] == "turn-left"
    assert sens["random respawn keep"].world["respawn_heading"] == "keep"
    assert "random ties turn-left" not in sens  # r = 1 never reads Q


def test_bad_experiment_name_exits_2():
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "experiment", "everything"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "choose one of" in r.stderr


@pytest.mark.process
def test_the_in_process_simulator_s_memory_is_measured_in_a_fresh_process():
    # (an experiment's worker runs many runs: its peak RSS is not one run's)
    from fleet.lab.experiment import inproc_memory

    mib = inproc_memory(1.0)
    assert 10.0 < mib < 200.0


def _alive(pid: int) -> bool:
    from pathlib import Path

    try:
        state = next(
            ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines() if ln.startswith("State:")
        )
    except (FileNotFoundError, StopIteration):
        return False
    return "Z" not in state.split()[1]  # (a zombie has ended)


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "sig, to_all",
    [("SIGTERM", False), ("SIGINT", False), ("SIGTERM", True)],
    ids=["sigterm", "ctrl-c", "sigterm-to-every-process"],
)
def test_a_stopped_experiment_stops_its_worker_processes_too(tmp_path, sig, to_all):
    # SIGTERM (or Ctrl-C) to an experiment running its runs on 2 worker processes, or SIGTERM to
    # it and its workers at once (`pkill -f`): the command ends, saying what it kept, and no
    # worker is left behind (they had inherited its SIGTERM handler: a worker told to stop took
    # it as its run's failure and waited for the next, and the command waited for them)
    import signal
    import time

    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fleet",
            "experiment",
            "throughput",
            "--scenario",
            "pier",
            "--counts",
            "2,3",
            "--repeats",
            "3",
            "--duration",
            "120",
            "--warmup",
            "0",
            "--jobs",
            "2",
            "--out",
            str(tmp_path / "tp"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    kids: list[int] = []
    for _ in range(200):
        out = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
        kids = [int(k) for k in out]
        if len(kids) >= 2:
            break
        time.sleep(0.1)
    assert len(kids) >= 2, "the workers did not start"
    time.sleep(2.0)  # (in their runs by now)
    p.send_signal(getattr(signal, sig))
    if to_all:
        for k in kids:
            os.kill(k, signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "interrupted" in err and "Traceback" not in err
    deadline = time.monotonic() + 10
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(k) for k in kids), f"workers left running: {[k for k in kids if _alive(k)]}"
