"""Negotiation over Zenoh: the agents' intents flow between their processes, on their cells'
keys, without the world in the loop; the same rule in process gives the same run; forged
intents are dropped and counted."""

import json
import subprocess
import threading
import time

import pytest

from tests.integration.conftest import fleet_cmd

pytestmark = [pytest.mark.process, pytest.mark.timeout(240)]

COMMON = [
    "--clock",
    "lockstep",
    "--agents",
    "8",
    "--obstacles",
    "40",
    "--size",
    "300x250",
    "--duration",
    "10",
    "--seed",
    "3",
    "--json",
    "--no-progress",
]


def run(*args: str, negotiate: bool = True, timeout: float = 180) -> dict:
    r = subprocess.run(
        fleet_cmd("run", *COMMON, *(["--negotiate"] if negotiate else []), *args),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stderr[-1500:]
    return json.loads(r.stdout)


def test_negotiating_agent_processes_give_the_run_of_the_same_rule_in_process(tmp_path, run_id):
    z = run("--run", run_id, "--no-dashboard", "--out", str(tmp_path / "z"))
    i = run("--transport", "inproc", "--out", str(tmp_path / "i"))
    assert z["digest"] == i["digest"] and z["collisions"] == i["collisions"]
    nz, ni = z["negotiation"], i["negotiation"]
    assert nz["intents_sent"] == ni["intents_sent"] > 0 and nz["yields"] == ni["yields"] > 0
    # every intent reached its neighbours (the counts of deliveries differ only by the timing of
    # a cell's subscription changing)
    assert abs(nz["intents_heard"] - ni["intents_heard"]) <= 0.02 * ni["intents_heard"]
    assert z["processes"] == 10 and z["rejected_messages"] == 0
    plain = run("--transport", "inproc", "--out", str(tmp_path / "p"), negotiate=False)
    assert plain["digest"] != i["digest"]  # (the rule changed the run)


def test_yielding_by_turning_with_a_rotating_priority_is_the_same_rule_over_zenoh(tmp_path, run_id):
    rule = ("--yield-by", "turn", "--priority", "rotating", "--rotate-ticks", "50")
    z = run(*rule, "--run", run_id, "--no-dashboard", "--out", str(tmp_path / "z"))
    i = run(*rule, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert z["digest"] == i["digest"] and z["agent_collisions"] == i["agent_collisions"]
    assert z["negotiation"]["yields"] == i["negotiation"]["yields"] > 0
    waiting = run("--transport", "inproc", "--out", str(tmp_path / "w"))
    assert waiting["digest"] != i["digest"]  # (turning is another rule)


def test_intents_in_the_look_ahead_are_the_same_over_zenoh_as_in_process(tmp_path, run_id):
    rule = ("--yield-by", "turn", "--intents-ahead", "--approach", "cardinal")
    z = run(*rule, "--run", run_id, "--no-dashboard", "--out", str(tmp_path / "z"))
    i = run(*rule, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert z["digest"] == i["digest"] and z["agent_collisions"] == i["agent_collisions"]
    blind = run(
        "--yield-by", "turn", "--approach", "cardinal", "--transport", "inproc", "--out", str(tmp_path / "b")
    )
    assert blind["digest"] != i["digest"]  # (the learners learnt from the intents)


def test_forged_intents_are_dropped_and_counted(tmp_path, run_id):
    from fleet.wire.messages import encode
    from fleet.wire.transport import free_port, make_config, open_session

    out, endpoint = tmp_path / "z", f"tcp/127.0.0.1:{free_port()}"
    p = subprocess.Popen(
        fleet_cmd(
            "run",
            *COMMON,
            "--negotiate",
            "--run",
            run_id,
            "--no-dashboard",
            "--out",
            str(out),
            "--listen",
            endpoint,
            "--duration",
            "30",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stop = threading.Event()

    def forge():
        time.sleep(4.0)  # the fleet is up
        with open_session(make_config("client", connect=[endpoint])) as s:
            keys = [f"fleet/{run_id}/cell/{x}/{y}/intent" for x in range(-1, 4) for y in range(-1, 4)]
            while not stop.is_set():
                for k in keys:
                    s.put(k, b"\xc1 not msgpack")
                    s.put(k, encode("intent", id=0, t=1, x=float("nan"), y=0.0, nx=0.0, ny=0.0))
                time.sleep(0.05)

    th = threading.Thread(target=forge, daemon=True)
    th.start()
    try:
        stdout, stderr = p.communicate(timeout=200)
    finally:
        stop.set()
        th.join(10)
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, stderr[-1500:]
    s = json.loads(stdout)
    assert s["rejected_messages"] > 0 and s["ticks"] == 30 * 125
    assert s["negotiation"]["intents_sent"] > 0
