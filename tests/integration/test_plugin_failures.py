"""A plug-in learner that fails stops its run with one clear line and a non-zero exit, on both
transports (not a traceback a decision in a log behind a normal-looking summary); a plug-in
that hangs does not keep a run from ending on SIGTERM."""

import os
import signal
import subprocess
import time

import pytest

from tests.integration.conftest import fleet_cmd, procs_of

pytestmark = [pytest.mark.process, pytest.mark.timeout(240)]

SMALL = ["--agents", "3", "--obstacles", "30", "--duration", "5", "--clock", "lockstep"]


@pytest.mark.parametrize("transport", ["inproc", "zenoh"])
@pytest.mark.parametrize(
    "plugin,words",
    [("Raises", "failed at step 2: ValueError: boom"), ("HugeState", "is not an index of its table")],
)
def test_a_failing_plug_in_ends_the_run_with_one_line(tmp_path, run_id, transport, plugin, words):
    out = tmp_path / "run"
    r = subprocess.run(
        fleet_cmd(
            "run",
            *SMALL,
            "--transport",
            transport,
            "--run",
            run_id,
            "--no-dashboard",
            "--learner",
            f"tests.agent.plugin:{plugin}",
            "--out",
            str(out),
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 1, r.stderr[-2000:]
    assert last.startswith("fleet: run failed:") and f"tests.agent.plugin:{plugin}" in last and words in last
    assert "Traceback" not in r.stderr
    if transport == "zenoh":  # the agent said it once and stopped: no log flood
        logs = sorted((out / "logs").glob("agent-*.log"))
        assert logs and max(p.stat().st_size for p in logs) < 10_000
        assert any(words in p.read_text() for p in logs)
        assert "Traceback" not in "".join(p.read_text() for p in logs)


def _sigterm_after_start(cmd, env, wait_s=5.0):
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(wait_s)  # (the plug-in is in its first step by now)
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        pytest.fail("the run did not end within 60 s of SIGTERM")
    return p.returncode, err, time.monotonic() - t0


def test_sigterm_ends_an_in_process_run_whose_plug_in_hangs(tmp_path):
    env = {**os.environ, "FLEET_STUCK_S": "3"}  # (30 s by default: the grace of a clean stop)
    rc, err, secs = _sigterm_after_start(
        fleet_cmd(
            "run",
            *SMALL,
            "--duration",
            "60",
            "--transport",
            "inproc",
            "--learner",
            "tests.agent.plugin:Sleeps",
            "--out",
            str(tmp_path / "run"),
        ),
        env,
    )
    assert rc == 130 and err.strip().splitlines()[-1] == "fleet: interrupted" and secs < 15, (
        rc,
        secs,
        err[-500:],
    )
    assert (tmp_path / "run" / "config.json").exists()  # what it had is still written


def test_sigterm_ends_a_zenoh_run_whose_plug_ins_hang(tmp_path, run_id):
    rc, err, secs = _sigterm_after_start(
        fleet_cmd(
            "run",
            *SMALL,
            "--duration",
            "60",
            "--run",
            run_id,
            "--no-dashboard",
            "--learner",
            "tests.agent.plugin:Sleeps",
            "--out",
            str(tmp_path / "run"),
        ),
        dict(os.environ),
    )
    assert secs < 20, (secs, err[-500:])
    time.sleep(1)
    assert procs_of(run_id) == []  # no learner left behind, stuck


def test_a_learner_process_stuck_in_its_plug_in_exits_by_itself(tmp_path, run_id, spawn):
    # `fleet agent` on its own (no supervisor to kill it): told to stop, it exits STUCK_S later
    from fleet.wire.transport import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    spawn(
        fleet_cmd(
            "world",
            "--listen",
            ep,
            "--run",
            run_id,
            "--agents",
            "1",
            "--obstacles",
            "10",
            "--duration",
            "60",
            "--clock",
            "lockstep",
            "--learner",
            "tests.agent.plugin:Sleeps",
            "--join-timeout",
            "20",
        )
    )
    rc, err, secs = _sigterm_after_start(
        fleet_cmd(
            "agent",
            "--connect",
            ep,
            "--run",
            run_id,
            "--id",
            "0",
            "--learner",
            "tests.agent.plugin:Sleeps",
            "--checkpoint-dir",
            str(tmp_path / "ck"),
        ),
        {**os.environ, "FLEET_STUCK_S": "2"},
        wait_s=6.0,
    )
    assert rc == 3 and "a learner stuck in its step?" in err and secs < 15, (rc, secs, err[-800:])
