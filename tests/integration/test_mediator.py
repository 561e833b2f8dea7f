"""The mediator as a process of its own: `fleet run --mediator` starts it, its advice flows to
the agents over Zenoh, it may die and come back while the fleet goes on, and nothing is left
behind (the run_id fixture fails the test on any process left)."""

import json
import os
import signal
import subprocess

import pytest

from tests.integration.conftest import fleet_cmd, procs_of, wait_until

pytestmark = [pytest.mark.process, pytest.mark.timeout(240)]


def test_fleet_run_with_a_mediator_that_is_killed_and_comes_back(tmp_path, run_id):
    out = tmp_path / "run"
    p = subprocess.Popen(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "20",
            "--obstacles",
            "60",
            "--size",
            "300x250",
            "--duration",
            "60",
            "--seed",
            "3",
            "--mediator",
            "--run",
            run_id,
            "--no-dashboard",
            "--out",
            str(out),
            "--json",
            "--no-progress",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:

        def mediator_pid():
            return next((pid for pid, cmd in procs_of(run_id) if "fleet.mediator.node" in cmd), None)

        wait_until(
            lambda: mediator_pid() is not None and (out / "logs" / "mediator.log").exists(),
            60,
            "the mediator process",
        )
        first = mediator_pid()
        wait_until(
            lambda: (out / "series.csv").exists() and len((out / "series.csv").read_text().splitlines()) > 5,
            90,
            "the fleet under way",
        )
        os.kill(first, signal.SIGKILL)
        wait_until(lambda: mediator_pid() not in (None, first) or p.poll() is not None, 60, "a new mediator")
        stdout, stderr = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 0, stderr[-1500:]
    s = json.loads(stdout)
    assert s["ticks"] == 60 * 125 and s["restarts"] >= 1  # the run went on, and the mediator came back
    assert s["mediator"]["advice"] > 0 and s["mediator"]["told_to_wait"] > 0  # its advice reached the monitor
    log = (out / "logs" / "mediator.log").read_text()
    assert (
        log.count("watching the world's snapshots") == 2 and "told" in log
    )  # two lives; the second ended well


def test_a_steering_mediator_s_headings_reach_the_agent_processes(tmp_path, run_id):
    r = subprocess.run(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "20",
            "--obstacles",
            "60",
            "--size",
            "300x250",
            "--duration",
            "30",
            "--seed",
            "3",
            "--mediator",
            "--mediation",
            "steer",
            "--run",
            run_id,
            "--no-dashboard",
            "--out",
            str(tmp_path / "run"),
            "--json",
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert r.returncode == 0, r.stderr[-1500:]
    s = json.loads(r.stdout)
    assert s["mediator"]["steered"] > 0 and s["mediator"]["told_to_wait"] == 0 and s["rejected_messages"] == 0
    plain = subprocess.run(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "20",
            "--obstacles",
            "60",
            "--size",
            "300x250",
            "--duration",
            "30",
            "--seed",
            "3",
            "--transport",
            "inproc",
            "--out",
            str(tmp_path / "plain"),
            "--json",
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=200,
    )
    assert json.loads(plain.stdout)["digest"] != s["digest"]  # the headings changed what the agents did
    log = (tmp_path / "run" / "logs" / "mediator.log").read_text()
    assert "steered" in log
