"""The distributed fleet with real OS processes over a local Zenoh session (loopback only).

Every test has hard timeouts: on each subprocess call, and pytest-timeout's limit.
"""

import csv
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from fleet.monitor.summary import SUMMARY_KEYS
from tests.integration.conftest import agent_pid, fleet_cmd, module_cmd, procs_of, series_rows, wait_until

pytestmark = pytest.mark.process

INTERFACE_KEYS = set(SUMMARY_KEYS)


def assert_same_run(a: dict, b: dict) -> None:
    """Two summaries of the same run: the digest and every figure of the world equal."""
    for key in (
        "digest",
        "collisions",
        "collision_events",
        "obstacle_collisions",
        "agent_collisions",
        "leaves",
        "distance",
        "ticks",
        "decisions",
        "mean_reward",
    ):
        assert a[key] == b[key], key


def _cmdline(d) -> bytes:
    try:
        return (d / "cmdline").read_bytes()
    except OSError:
        return b""


def fleet_run(*args, timeout=180):
    r = subprocess.run(fleet_cmd("run", "--json", *args), capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


def test_run_to_completion_matches_what_the_monitor_wrote(tmp_path, run_id):
    out = tmp_path / "run"
    s = fleet_run(
        "--clock",
        "lockstep",
        "--agents",
        "4",
        "--obstacles",
        "60",
        "--duration",
        "6",
        "--seed",
        "2",
        "--run",
        run_id,
        "--out",
        str(out),
    )
    assert INTERFACE_KEYS <= set(s)
    assert s["transport"] == "zenoh" and s["processes"] == 6 and s["agents"] == 4 and s["ticks"] == 750
    assert json.loads((out / "summary.json").read_text()) == s
    rows = list(csv.DictReader((out / "series.csv").open()))
    assert [int(r["second"]) for r in rows] == list(range(6))
    assert sum(int(r["collisions"]) for r in rows) == s["collisions"]
    assert sum(float(r["distance"]) for r in rows) == pytest.approx(s["distance"])
    assert sorted(p.name for p in (out / "qtables").iterdir()) == [f"agent-{i}.qtable" for i in range(4)]
    assert all(
        isinstance(s["rss_mb"][k], float) and s["rss_mb"][k] > 0 for k in ("world", "monitor", "agent_max")
    )
    assert s["rejected_messages"] == 0 and s["deadline_misses"] == 0


def test_zenoh_logs_go_to_stderr_and_the_json_stays_clean(tmp_path, run_id):
    r = subprocess.run(
        fleet_cmd(
            "run",
            "--json",
            "--clock",
            "lockstep",
            "--agents",
            "2",
            "--obstacles",
            "40",
            "--duration",
            "2",
            "--run",
            run_id,
            "--out",
            str(tmp_path / "run"),
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "FLEET_ZENOH_LOG": "info"},
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout)["ticks"] == 250  # stdout holds the summary and nothing else
    assert "zenoh::" in r.stderr  # the supervisor's own Zenoh logs
    assert "zenoh::" in (tmp_path / "run" / "logs" / "world.log").read_text()


def test_run_passes_its_zenoh_config_file_to_every_process(tmp_path, run_id):
    conf = tmp_path / "lowlatency.json5"
    conf.write_text("{transport: {unicast: {lowlatency: true, qos: {enabled: false}}}}")
    out = tmp_path / "run"
    r = subprocess.run(
        fleet_cmd(
            "run",
            "--json",
            "--clock",
            "lockstep",
            "--agents",
            "2",
            "--obstacles",
            "40",
            "--duration",
            "2",
            "--run",
            run_id,
            "--out",
            str(out),
            "--no-progress",
            "--zenoh-config",
            str(conf),
        ),
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "FLEET_ZENOH_LOG": "debug"},
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout)["ticks"] == 250
    for name in ("world", "monitor", "agent-0", "agent-1"):  # each link negotiated the file's transport
        assert "lowlatency: true" in (out / "logs" / f"{name}.log").read_text(), name


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_zenoh_and_inproc_give_the_same_run(tmp_path, run_id, approach):
    common = [
        "--clock",
        "lockstep",
        "--agents",
        "6",
        "--obstacles",
        "80",
        "--duration",
        "8",
        "--seed",
        "11",
        "--approach",
        approach,
    ]
    z = fleet_run(*common, "--run", run_id, "--out", str(tmp_path / "z"))
    i = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert_same_run(z, i)
    assert z["processes"] == 8 and i["processes"] == 1


def test_a_scenario_with_walls_gives_the_same_run_over_zenoh_and_in_process(tmp_path, run_id):
    # the pier: walls and a corridor; the world process builds them from the spec it is given
    common = ["--clock", "lockstep", "--agents", "4", "--duration", "3", "--seed", "5", "--scenario", "pier"]
    z = fleet_run(*common, "--run", run_id, "--out", str(tmp_path / "z"))
    i = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert_same_run(z, i)
    assert (
        z["border_obstacles"] == i["border_obstacles"] > 200 and z["obstacles"] == 0
    )  # the walls laid, no clutter


@pytest.mark.parametrize(
    "allocation, per_process",
    [("nearest", 1), ("mediator", 1), ("nearest", 2)],
    ids=["nearest", "mediator", "nearest-on-hosts"],
)
def test_bags_are_delivered_over_zenoh_processes_as_in_process_with_the_same_digest(
    tmp_path, run_id, allocation, per_process
):
    # the baggage hall (walls, pickups, dropoffs): the world serves the bags and tells each cart
    # its next waypoint; the reactive baseline drives; the bags go by the stations' contract net
    # (calls on their keys, the carts' answers on their acts, or a learner host's on its hact)
    # or by one allocator
    common = [
        "--clock",
        "lockstep",
        "--agents",
        "4",
        "--duration",
        "60",
        "--seed",
        "1",
        "--scenario",
        "hall",
        "--learner",
        "reactive",
        "--allocation",
        allocation,
    ]
    z = fleet_run(
        *common, "--run", run_id, "--out", str(tmp_path / "z"), "--agents-per-process", str(per_process)
    )
    i = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert_same_run(z, i)
    assert z["bags"] == i["bags"] and z["bags"]["delivered"] > 0 and z["rejected_messages"] == 0
    b = z["bags"]
    if allocation == "nearest":  # every award came from a cart's answer, none refused
        assert b["answers"] > 0 and b["refused_answers"] == 0 and b["assignments"] == 0
    else:  # every award came from the mediator process's answer to a board, none refused
        assert b["answers"] == 0 and b["assignments"] > 0 and b["refused_assignments"] == 0
        log = (tmp_path / "z" / "logs" / "mediator.log").read_text()
        assert re.search(r"assigned bags on [1-9]\d* boards", log), log


@pytest.mark.parametrize(
    "finer, states",
    [(["--levels", "3"], 81), (["--second-sensor"], 81), (["--partitions", "8", "--levels", "3"], 6561)],
    ids=["81-states", "second-sensor", "8x3"],
)
def test_finer_partitions_and_the_second_sensor_give_the_same_run_in_both_transports(
    tmp_path, run_id, finer, states
):
    from fleet.agent.qtable import QTable

    # agents close together (so that scans hold agents), one process each and a learner host of 3
    common = [
        "--clock",
        "lockstep",
        "--agents",
        "6",
        "--obstacles",
        "60",
        "--size",
        "300x250",
        "--duration",
        "8",
        "--seed",
        "3",
        "--approach",
        "cardinal",
        *finer,
    ]
    z = fleet_run(*common, "--run", run_id, "--out", str(tmp_path / "z"))
    h = fleet_run(*common, "--agents-per-process", "3", "--out", str(tmp_path / "h"))
    i = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert_same_run(z, i)
    assert_same_run(h, i)
    assert z["rejected_messages"] == 0 and h["rejected_messages"] == 0
    q = QTable.load(tmp_path / "z" / "qtables" / "agent-0.qtable", "cardinal", states)[0]
    assert sum(1 for v in q.visits if v) > 1  # more than one state reached


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_the_zenoh_fleet_gives_the_pinned_digest(tmp_path, run_id, approach):
    from tests.run.test_digest_pinned import PINNED, PINNED_ARGS

    s = fleet_run(
        *PINNED_ARGS, "--approach", approach, "--run", run_id, "--out", str(tmp_path / "z"), "--no-dashboard"
    )
    assert (s["digest"], s["collisions"]) == PINNED[approach]


def test_a_blocking_world_gives_its_pinned_digest_over_zenoh_and_on_a_learner_host(tmp_path, run_id):
    # contact = "block" (issue 47): the world settles the moves, so every transport runs it alike
    from tests.run.test_digest_pinned import PINNED_ARGS, PINNED_BLOCK

    args = [*PINNED_ARGS, "--contact", "block", "--no-dashboard"]
    z = fleet_run(*args, "--run", run_id, "--out", str(tmp_path / "z"))
    h = fleet_run(*args, "--agents-per-process", "5", "--out", str(tmp_path / "h"))
    assert (z["digest"], z["collisions"]) == (h["digest"], h["collisions"]) == PINNED_BLOCK
    assert z["leaves"] == 0 and z["rejected_messages"] == 0


def test_contacts_stuck_carts_and_deadlocks_are_the_same_over_zenoh_as_in_process(tmp_path, run_id):
    # issue 47, item 5: the world's events carry them to the monitor; in process they go
    # straight into the metrics: the same figures, the same series
    from fleet.monitor.summary import JAM_KEYS

    args = [
        "--clock",
        "lockstep",
        "--agents",
        "30",
        "--obstacles",
        "100",
        "--size",
        "400x300",
        "--duration",
        "6",
        "--seed",
        "3",
        "--contact",
        "block",
        "--stuck-after",
        "0.2",
        "--no-dashboard",
    ]
    z = fleet_run(*args, "--agents-per-process", "15", "--run", run_id, "--out", str(tmp_path / "z"))
    i = fleet_run(*args, "--transport", "inproc", "--no-progress", "--out", str(tmp_path / "i"))
    assert z["digest"] == i["digest"]
    assert {k: z[k] for k in JAM_KEYS} == {k: i[k] for k in JAM_KEYS}
    assert z["contacts"] > 0 and z["deadlocks"] > 0  # (both seen: the comparison saw them)
    series = [list(csv.DictReader((tmp_path / d / "series.csv").open())) for d in ("z", "i")]
    assert [r["deadlocks"] for r in series[0]] == [r["deadlocks"] for r in series[1]]


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_learner_hosts_give_the_same_run_as_one_process_per_agent(tmp_path, run_id, approach):
    from fleet.agent.qtable import QTable

    common = [
        "--clock",
        "lockstep",
        "--agents",
        "7",
        "--obstacles",
        "80",
        "--duration",
        "8",
        "--seed",
        "5",
        "--approach",
        approach,
    ]
    one = fleet_run(*common, "--run", run_id, "--out", str(tmp_path / "one"))
    hosted = fleet_run(*common, "--agents-per-process", "3", "--out", str(tmp_path / "hosted"))
    assert_same_run(hosted, one)
    assert one["processes"] == 9 and hosted["processes"] == 5  # hosts of 3, 3 and 1 learners
    assert hosted["rejected_messages"] == 0
    n_states = 500 if approach == "angle-distance" else 16
    for i in range(7):
        a = QTable.load(tmp_path / "one" / "qtables" / f"agent-{i}.qtable", approach, n_states)[0]
        b = QTable.load(tmp_path / "hosted" / "qtables" / f"agent-{i}.qtable", approach, n_states)[0]
        assert a.q == b.q and a.visits == b.visits, i
    assert "3 learners (3..5)" in (tmp_path / "hosted" / "logs" / "host-3.log").read_text()


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_vectorised_learner_hosts_give_the_same_run_as_in_process(tmp_path, run_id, approach):
    # hosts of 32 learners step them with numpy (host/batch.py); in process, the scalar learners
    common = [
        "--clock",
        "lockstep",
        "--agents",
        "64",
        "--obstacles",
        "250",
        "--duration",
        "6",
        "--seed",
        "8",
        "--approach",
        approach,
    ]
    hosted = fleet_run(*common, "--agents-per-process", "32", "--run", run_id, "--out", str(tmp_path / "h"))
    inproc = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert_same_run(hosted, inproc)
    assert "batch (numpy)" in (tmp_path / "h" / "logs" / "host-32.log").read_text()


def test_a_host_of_thousands_gets_every_final_report_to_the_monitor(tmp_path, run_id):
    # 2,000 final reports at the done: the world's router stays up until the learners are gone
    # (it used to close at once, and most of them were lost: a wrong digest)
    common = [
        "--clock",
        "lockstep",
        "--agents",
        "2000",
        "--obstacles",
        "2000",
        "--size",
        "6000x4000",
        "--duration",
        "0.2",
        "--seed",
        "3",
    ]
    hosted = fleet_run(
        *common,
        "--agents-per-process",
        "2000",
        "--no-dashboard",
        "--run",
        run_id,
        "--out",
        str(tmp_path / "h"),
        timeout=240,
    )
    inproc = fleet_run(*common, "--transport", "inproc", "--out", str(tmp_path / "i"))
    assert hosted["agents"] == 2000 and hosted["digest"] == inproc["digest"]


def test_status_of_a_running_fleet(tmp_path, run_id, spawn):
    from fleet.wire.transport import free_port

    port = free_port()
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "3",
            "--obstacles",
            "50",
            "--duration",
            "8",
            "--run",
            run_id,
            "--out",
            str(out),
            "--listen",
            f"tcp/127.0.0.1:{port}",
            "--json",
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    r = subprocess.run(
        fleet_cmd("status", "--run", run_id, "--connect", f"tcp/127.0.0.1:{port}", "--json"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    for key in (
        "run",
        "tick",
        "agents_alive",
        "obstacles",
        "collisions",
        "leaves",
        "distance",
        "collisions_per_distance",
        "rejected_messages",
    ):
        assert key in st
    assert st["run"] == run_id and st["tick"] > 0 and st["agents_alive"] == 3 and st["obstacles"] == 50
    # the same question through a full Zenoh configuration file instead of --connect
    conf = tmp_path / "client.json5"
    conf.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:%d"] }, '
        "scouting: { multicast: { enabled: false } } }" % port
    )
    r2 = subprocess.run(
        fleet_cmd("status", "--run", run_id, "--zenoh-config", str(conf), "--json"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r2.returncode == 0, r2.stderr
    assert json.loads(r2.stdout)["tick"] >= st["tick"]
    out_s, _ = p.communicate(timeout=60)
    final = json.loads(out_s)
    assert final["ticks"] == 1000 and final["collisions"] >= st["collisions"]
    wrong = subprocess.run(
        fleet_cmd(
            "status", "--run", "nosuchrun", "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "1"
        ),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert wrong.returncode == 2 and len(wrong.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_agent_killed_with_sigkill_does_not_hang_the_world(tmp_path, run_id, spawn, clock):
    out = tmp_path / "run"
    duration = "20" if clock == "lockstep" else "6"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            clock,
            "--agents",
            "4",
            "--obstacles",
            "50",
            "--duration",
            duration,
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-restart",
        )
    )
    wait_until(lambda: series_rows(out) >= 2, 60, "two seconds of the run")
    victim = agent_pid(run_id, 1)
    os.kill(victim, signal.SIGKILL)
    killed_at = time.monotonic()
    out_s, err = p.communicate(timeout=90)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["ticks"] == int(float(duration) * 125)  # the run went to its end
    assert s["lockstep_timeouts"] == 0  # liveliness, not a timeout, dropped it
    log = (out / "logs" / "world.log").read_text()
    assert "agent 1 left" in log
    print(f"{clock}: run finished {time.monotonic() - killed_at:.1f} s after the kill")


def test_late_joiner_is_added(tmp_path, run_id, spawn):
    from fleet.wire.transport import free_port

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    out = tmp_path / "mon"
    world = spawn(
        fleet_cmd(
            "world",
            "--listen",
            ep,
            "--run",
            run_id,
            "--agents",
            "2",
            "--obstacles",
            "40",
            "--duration",
            "10",
            "--join-timeout",
            "20",
            "--out",
            str(tmp_path / "world"),
            "--admit-ids",
            "7",
        )
    )
    spawn(module_cmd("fleet.monitor.node", "--connect", ep, "--run", run_id, "--out", str(out)))
    for i in (0, 1):
        spawn(
            module_cmd(
                "fleet.agent.node",
                "--connect",
                ep,
                "--run",
                run_id,
                "--id",
                str(i),
                "--checkpoint-dir",
                str(tmp_path / "ck"),
            )
        )
    wait_until(lambda: series_rows(out) >= 2, 60, "two seconds of the run")
    spawn(
        module_cmd(
            "fleet.agent.node",
            "--connect",
            ep,
            "--run",
            run_id,
            "--id",
            "7",
            "--checkpoint-dir",
            str(tmp_path / "ck"),
        )
    )
    stranger = spawn(
        module_cmd(
            "fleet.agent.node",
            "--connect",
            ep,
            "--run",
            run_id,
            "--id",
            "8",
            "--checkpoint-dir",
            str(tmp_path / "ck"),
        )
    )  # not admitted: never joins
    _, err = world.communicate(timeout=60)
    assert world.returncode == 0, err[-2000:]
    joined = [line for line in err.splitlines() if "agent 7 joined at tick" in line]
    assert joined and not any("agent 8 joined" in line for line in err.splitlines())
    stranger.communicate(timeout=30)
    tick = int(joined[0].rsplit(" ", 1)[1])
    assert tick > 0
    wait_until(lambda: (out / "summary.json").exists(), 20, "the monitor's summary")
    s = json.loads((out / "summary.json").read_text())
    assert s["agents"] == 3 and s["rejected_messages"] >= 1  # agent 8's token, refused and counted
    rows = {r["agent"]: r for r in csv.DictReader((out / "agents.csv").open())}
    assert "8" not in rows
    assert 0 < int(rows["7"]["decisions"]) <= 1250 - tick  # it decided only once it had joined


def wait_for_tokens(ep: str, key: str, n: int, what: str) -> None:
    """Wait until ``n`` liveliness tokens under ``key`` are up at the router ``ep``."""
    from fleet.wire.transport import make_config, open_session

    with open_session(make_config("client", connect=[ep])) as s:
        wait_until(
            lambda: sum(1 for r in s.liveliness().get(key, timeout=1.0) if r.ok is not None) == n, 60, what
        )


@pytest.mark.timeout(30)
def test_a_publisher_is_listened_to_only_while_a_subscriber_matches():
    # the world builds its events and snapshots, a learner its checkpoint messages, only for a
    # listener (fleet.wire.transport.listened): a client's subscription reaches the router's
    # publisher, and its end is seen too
    from fleet.wire.transport import free_port, listened, make_config, open_session

    ep = f"tcp/127.0.0.1:{free_port()}"
    with open_session(make_config("router", listen=[ep])) as world:
        pub = world.declare_publisher("t/world/snapshot")
        assert not listened(pub)
        with open_session(make_config("client", connect=[ep])) as viewer:
            sub = viewer.declare_subscriber("t/world/*", lambda sample: None)
            wait_until(lambda: listened(pub), 10, "the subscription at the router")
            sub.undeclare()
            wait_until(lambda: not listened(pub), 10, "the end of the subscription")


def test_the_first_tick_waits_for_a_late_monitor(tmp_path, run_id, spawn):
    """With --wait-monitor (as fleet run starts it) the world does not tick before the monitor
    is up, so a slow monitor misses nothing; without it, what a late monitor missed is counted."""
    from fleet.wire.keys import Keys
    from fleet.wire.transport import free_port

    common = ["--clock", "lockstep", "--agents", "2", "--obstacles", "40", "--seed", "3"]
    for wait, duration in ((True, "4"), (False, "60")):
        ep = f"tcp/127.0.0.1:{free_port()}"
        run, out = f"{run_id}{'w' if wait else 'n'}", tmp_path / f"mon-{wait}"
        world = spawn(
            fleet_cmd(
                "world",
                "--listen",
                ep,
                "--run",
                run,
                *common,
                "--duration",
                duration,
                "--join-timeout",
                "60",
                "--out",
                str(tmp_path / f"world-{wait}"),
                *(["--wait-monitor"] if wait else []),
            )
        )
        for i in (0, 1):
            spawn(
                module_cmd(
                    "fleet.agent.node",
                    "--connect",
                    ep,
                    "--run",
                    run,
                    "--id",
                    str(i),
                    "--checkpoint-dir",
                    str(tmp_path / f"ck-{wait}"),
                )
            )
        wait_for_tokens(ep, Keys(run).alive_agent_all, 2, "both agents' tokens")
        time.sleep(1.0)  # the agents are up long before the monitor (without the wait, it ticks)
        mon_log = tmp_path / f"monitor-{wait}.log"
        with mon_log.open("w") as f:
            mon = spawn(
                module_cmd("fleet.monitor.node", "--connect", ep, "--run", run, "--out", str(out)), stderr=f
            )
        _, err = world.communicate(timeout=120)
        assert world.returncode == 0, err[-2000:]
        assert mon.wait(30) == 0
        s = json.loads((out / "summary.json").read_text())
        if wait:
            inproc = fleet_run(
                *common, "--duration", duration, "--transport", "inproc", "--out", str(tmp_path / "i")
            )
            assert s["events_missed"] == 0
            assert_same_run(s, inproc)  # every tick counted: the figures of the same run in one process
        else:
            assert s["events_missed"] > 0
            assert f"joined at tick {s['events_missed']}:" in mon_log.read_text()
        rows = list(csv.DictReader((out / "series.csv").open()))
        assert sum(int(r["collisions"]) for r in rows) == s["collisions"]


def test_realtime_starts_with_a_barrier_tick(tmp_path, run_id, spawn):
    """Realtime's first tick waits for every agent (up to --agent-timeout), as a lockstep tick
    would, and only then starts the clock: an agent slow to give its first answer (here frozen
    for a second) costs no deadline misses, where without the barrier it would miss ~125."""
    from fleet.wire.keys import Keys
    from fleet.wire.transport import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "mon"
    world = spawn(
        fleet_cmd(
            "world",
            "--listen",
            ep,
            "--run",
            run_id,
            "--clock",
            "realtime",
            "--agents",
            "2",
            "--obstacles",
            "40",
            "--duration",
            "3",
            "--join-timeout",
            "60",
            "--agent-timeout",
            "5",
            "--wait-monitor",
            "--json",
            "--out",
            str(tmp_path / "world"),
        )
    )
    agents = [
        spawn(
            module_cmd(
                "fleet.agent.node",
                "--connect",
                ep,
                "--run",
                run_id,
                "--id",
                str(i),
                "--checkpoint-dir",
                str(tmp_path / "ck"),
            )
        )
        for i in (0, 1)
    ]
    keys = Keys(run_id)
    wait_for_tokens(ep, keys.alive_agent_all, 2, "both agents' tokens")
    os.kill(agents[1].pid, signal.SIGSTOP)  # alive, but it will not answer the first tick for a while
    try:
        spawn(module_cmd("fleet.monitor.node", "--connect", ep, "--run", run_id, "--out", str(out)))
        wait_for_tokens(ep, keys.alive_monitor, 1, "the monitor's token")  # the world starts
        time.sleep(1.0)
    finally:
        os.kill(agents[1].pid, signal.SIGCONT)
    out_s, err = world.communicate(timeout=120)
    assert world.returncode == 0, err[-2000:]
    done = json.loads(out_s)
    assert done["t"] == 375
    assert done["latency_ms"]["max"] >= 500  # tick 0 waited for the frozen agent
    # and its second of silence was not ~125 misses (the frozen second alone would be that many;
    # the run's other 2 s on a loaded 2-core machine have cost up to 67: make test, 2026-12-22)
    assert done["late"] < 90


def _nice_of(stat: Path) -> int:
    return int(stat.read_text().rsplit(")", 1)[1].split()[16])  # field 19: nice


@pytest.mark.parametrize("extra,want", [([], 0), (["--monitor-nice", "10"], 10)])
def test_the_monitor_s_aggregating_thread_can_yield_the_cpu(tmp_path, run_id, extra, want):
    """--monitor-nice N lowers the priority of the monitor's main thread (which decodes and
    aggregates) by N; its Zenoh threads (rx-*, tx-*), started before, and the world and the
    agents stay at nice 0, and the run is whole."""
    p = subprocess.Popen(
        fleet_cmd(
            "run",
            "--json",
            "--run",
            run_id,
            "--clock",
            "realtime",
            "--agents",
            "2",
            "--obstacles",
            "20",
            "--duration",
            "3",
            "--no-dashboard",
            "--no-progress",
            "--out",
            str(tmp_path / "r"),
            *extra,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        seen = {}

        def running():
            for d in Path("/proc").iterdir():  # the run's processes: their command lines name its directory
                cmd = _cmdline(d).decode(errors="replace")
                if not d.name.isdigit() or str(tmp_path) not in cmd:
                    continue
                for module in ("fleet.monitor.node", "fleet.world.node", "fleet.agent.node"):
                    if module in cmd:
                        try:
                            seen[module] = _nice_of(d / "stat")
                            if module == "fleet.monitor.node":
                                seen["zenoh"] = {
                                    _nice_of(t / "stat")
                                    for t in (d / "task").iterdir()
                                    if (t / "comm").read_text().startswith(("rx-", "tx-"))
                                }
                        except (OSError, IndexError):
                            pass
            return len(seen) == 4 and seen["fleet.monitor.node"] == want and seen["zenoh"]

        wait_until(
            lambda: running() or p.poll() is not None, 60, f"a running fleet with its monitor at nice {want}"
        )
        out, err = p.communicate(timeout=120)
    finally:
        p.kill()
    assert p.returncode == 0, err[-2000:]
    assert seen.get("fleet.monitor.node") == want, seen
    assert seen["zenoh"] == {0} and seen["fleet.world.node"] == seen["fleet.agent.node"] == 0
    assert json.loads(out)["ticks"] == 375


def shm_files() -> set[str]:
    """/dev/shm's files, less Python multiprocessing's semaphores (``sem.mp-*``): a test on the
    other worker with a process pool (an experiment's ``--jobs 2``) makes and removes them while
    this one runs; a fleet run uses no multiprocessing lock."""
    if not Path("/dev/shm").is_dir():
        return set()
    return {f.name for f in Path("/dev/shm").glob("*") if not f.name.startswith("sem.mp-")}


@pytest.mark.parametrize(
    "when,sig", [("starting", signal.SIGTERM), ("running", signal.SIGINT), ("running", signal.SIGTERM)]
)
def test_ctrl_c_stops_the_fleet_and_leaves_no_process(tmp_path, run_id, spawn, when, sig):
    out = tmp_path / "run"
    shm_before = shm_files()
    p = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "3",
            "--obstacles",
            "50",
            "--run",
            run_id,
            "--out",
            str(out),
            "--checkpoint-every",
            "250",
        )
    )
    if when == "starting":
        wait_until(lambda: len(procs_of(run_id)) >= 3, 30, "the fleet's first processes")
    else:
        wait_until(lambda: series_rows(out) >= 3, 60, "three seconds of the run")
        assert len(procs_of(run_id)) >= 5
    p.send_signal(sig)
    t0 = time.monotonic()
    out_s, err = p.communicate(timeout=30)
    took = time.monotonic() - t0
    print(f"{signal.Signals(sig).name} while {when}: exit after {took:.2f} s")
    if when == "starting" and p.returncode == 1:  # stopped before the first tick
        assert "stopped before the run began" in err, err[-2000:]
    else:
        assert p.returncode == 0, err[-2000:]
    assert procs_of(run_id) == []
    assert took < 10  # a hang detector; the measured figure is in the closing note
    for log in (out / "logs").iterdir():
        assert "Traceback" not in log.read_text(), log.name
    assert shm_files() - shm_before == set()  # no shared-memory file left behind
    if when == "running":
        assert f"run {run_id}" in out_s and "digest" in out_s
        s = json.loads((out / "summary.json").read_text())
        assert s["end"] == "stopped" and s["ticks"] > 0
        from fleet.agent.qtable import QTable

        for i in range(3):  # every learner's table flushed at exit
            _, meta = QTable.load(out / "qtables" / f"agent-{i}.qtable", "angle-distance", 500)
            assert meta["tick"] >= s["ticks"] - 250 - 10


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--ids", "5-2"], "empty"),
        (["--id", "1", "--ids", "0-3"], "either --id"),
        (["--ids", "0-3", "--host-id", "a/b"], "--host-id"),
        (["--id", "-1"], "non-negative"),
        (["--ids", "0-3", "--batch", "sometimes"], "--batch"),
    ],
)
def test_bad_agent_options_exit_2(args, msg):
    r = subprocess.run(
        fleet_cmd("agent", "--connect", "tcp/127.0.0.1:1", "--run", "x", *args),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr, r.stderr


def test_unreachable_connect_exits_2():
    r = subprocess.run(
        fleet_cmd(
            "agent", "--connect", "tcp/127.0.0.1:1", "--run", "x", "--id", "0", "--connect-timeout", "1"
        ),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "cannot open a zenoh session" in r.stderr


@pytest.mark.parametrize("value,msg", [("", "Unable to connect"), ("garbage", "is ZENOH_RUNTIME valid?")])
def test_a_bad_zenoh_runtime_variable_exits_2_with_one_error_line(value, msg):
    """Set but empty, ZENOH_RUNTIME is ignored (Zenoh would panic); invalid, it is named."""
    r = subprocess.run(
        fleet_cmd("agent", "--connect", "tcp/127.0.0.1:1", "--run", "x", "--id", "0"),
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "ZENOH_RUNTIME": value},
    )
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("fleet: error:")]
    assert len(errors) == 1 and msg in errors[0], r.stderr[-2000:]
    assert "Traceback" not in r.stderr


def test_runtime_commands_reach_the_world(tmp_path, run_id, spawn):
    from fleet.wire.transport import free_port

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "2",
            "--obstacles",
            "30",
            "--run",
            run_id,
            "--out",
            str(out),
            "--listen",
            ep,
            "--json",
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")

    def cmd(*args):
        r = subprocess.run(
            fleet_cmd("command", *args, "--run", run_id, "--connect", ep, "--json"),
            capture_output=True,
            text=True,
            timeout=30,
        )
        return r.returncode, (json.loads(r.stdout) if r.stdout.strip() else None), r.stderr

    def status():
        r = subprocess.run(
            fleet_cmd("status", "--run", run_id, "--connect", ep, "--json"),
            capture_output=True,
            text=True,
            timeout=30,
        )
        return json.loads(r.stdout)

    rc, reply, _ = cmd("add_obstacle", "300", "200")
    assert rc == 0 and reply["ok"] and isinstance(reply["result"]["id"], int)
    wait_until(lambda: status()["obstacles"] == 31, 10, "the world to report 31 obstacles")
    rc, reply, _ = cmd("remove_obstacle", str(reply["result"]["id"]))
    assert rc == 0 and reply["ok"]
    wait_until(lambda: status()["obstacles"] == 30, 10, "the world to report 30 obstacles again")
    rc, _, err = cmd("add_obstacle", "99999", "5")  # far outside: refused, with the reason
    assert rc == 2 and "outside" in err and len(err.strip().splitlines()) == 1
    rc, _, err = cmd("resize", "0", "0")
    assert rc == 2 and "refused" in err
    rc, _, _ = cmd("pause")
    assert rc == 0
    time.sleep(0.5)
    t1 = status()["tick"]
    time.sleep(1.0)
    assert status()["tick"] == t1  # paused: no tick goes by
    assert cmd("resume")[0] == 0
    wait_until(lambda: status()["tick"] > t1, 10, "ticks after resume")
    assert cmd("stop")[0] == 0
    out_s, err = p.communicate(timeout=30)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["end"] == "stopped" and s["obstacles"] == 30


def test_port_in_use_exits_2(tmp_path):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run(
            fleet_cmd(
                "run",
                "--agents",
                "1",
                "--duration",
                "1",
                "--listen",
                f"tcp/127.0.0.1:{port}",
                "--out",
                str(tmp_path / "r"),
            ),
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert r.returncode == 2 and "cannot listen" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_killing_the_supervisor_stops_its_fleet(tmp_path, run_id, spawn):
    out = tmp_path / "run"
    p = spawn(fleet_cmd("run", "--agents", "3", "--obstacles", "30", "--run", run_id, "--out", str(out)))
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    assert len(procs_of(run_id)) >= 5
    os.kill(p.pid, signal.SIGKILL)  # no chance to clean up: the children notice on their own
    p.wait(10)
    wait_until(lambda: procs_of(run_id) == [], 15, "the orphaned fleet to stop")
    s = json.loads((out / "summary.json").read_text())  # and it still ended in order
    assert s["end"] == "stopped"


def test_a_killed_agent_is_restarted_and_resumes_from_its_checkpoint(tmp_path, run_id, spawn):
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "40",
            "--duration",
            "40",
            "--checkpoint-every",
            "500",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
        )
    )
    wait_until(
        lambda: (out / "qtables" / "agent-1.qtable").exists() and series_rows(out) >= 8,
        90,
        "agent 1's first checkpoint",
    )
    os.kill(agent_pid(run_id, 1), signal.SIGKILL)
    out_s, err = p.communicate(timeout=120)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["restarts"] == 1 and s["processes"] == 6 and s["ticks"] == 5000
    log = (out / "logs" / "world.log").read_text()
    assert "agent 1 left" in log and log.count("agent 1 joined") == 2
    assert "loaded" in (out / "logs" / "agent-1.log").read_text()  # resumed from its checkpoint


def test_a_cart_killed_mid_task_is_restarted_and_its_bag_is_given_back_once(tmp_path, run_id, spawn):
    # the baggage hall with 2 busy carts: cart 0's process is killed with SIGKILL; the world
    # takes the cart out (its bag, if it had one, goes back to its pickup: the log says which),
    # the supervisor restarts it and it rejoins; the summary counts that bag once, and every bag
    # that came is delivered, waiting or on one of the 2 carts
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "2",
            "--duration",
            "120",
            "--seed",
            "2",
            "--scenario",
            "hall",
            "--learner",
            "reactive",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
        )
    )
    wait_until(lambda: series_rows(out) >= 40, 90, "40 simulated seconds")
    os.kill(agent_pid(run_id, 0), signal.SIGKILL)
    out_s, err = p.communicate(timeout=150)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    left = [ln for ln in (out / "logs" / "world.log").read_text().splitlines() if "agent 0 left" in ln]
    assert s["restarts"] == 1 and len(left) == 1
    b = s["bags"]
    assert b["reassigned"] == (1 if "its bag" in left[0] else 0)
    assert 0 <= b["bags"] - b["delivered"] - b["waiting"] <= 2 and b["delivered"] > 0


def test_an_agent_whose_checkpoint_is_corrupt_starts_afresh_and_the_summary_says_so(tmp_path, run_id, spawn):
    # issue 13, item 7: a corrupt checkpoint found during a run gave 5 failed restarts, the
    # agent never rejoined, and the run still exited 0
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "40",
            "--duration",
            "40",
            "--checkpoint-every",
            "500",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
        )
    )
    ckpt = out / "qtables" / "agent-1.qtable"
    wait_until(lambda: ckpt.exists() and series_rows(out) >= 8, 90, "agent 1's first checkpoint")
    pid = agent_pid(run_id, 1)
    os.kill(pid, signal.SIGSTOP)  # (no checkpoint of its own may overwrite the garbage)
    ckpt.write_bytes(b"\x00 not a table")
    os.kill(pid, signal.SIGKILL)
    out_s, err = p.communicate(timeout=120)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["restarts"] == 1 and s["ticks"] == 5000 and s["agents"] == 3
    assert s["checkpoints_lost"] == [1]
    assert "unreadable" in (out / "logs" / "agent-1.log").read_text()
    assert (out / "qtables" / "agent-1.qtable.corrupt").exists()


def test_a_frozen_agent_stalls_lockstep_once_not_every_tick(tmp_path, run_id, spawn):
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "40",
            "--duration",
            "30",
            "--agent-timeout",
            "1",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-restart",
        )
    )
    wait_until(lambda: series_rows(out) >= 3, 60, "three seconds of the run")
    victim = agent_pid(run_id, 2)
    os.kill(victim, signal.SIGSTOP)  # frozen, but its link and token stay up
    t0 = time.monotonic()
    try:
        wait_until(lambda: series_rows(out) >= 15, 60, "the fleet to go on without the frozen agent")
    finally:
        os.kill(victim, signal.SIGCONT)
    took = time.monotonic() - t0
    out_s, err = p.communicate(timeout=90)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["ticks"] == 3750
    assert 1 <= s["lockstep_timeouts"] <= 3  # one timeout, not one per tick
    print(f"12 simulated seconds past the freeze took {took:.1f} s of wall time")


@pytest.mark.parametrize("per_process", [1, 2])
def test_fuzz_on_every_key_changes_nothing(tmp_path, run_id, spawn, per_process):
    """Garbage on every key any process subscribes to, and well-formed forgeries (a new epoch far
    ahead, a far-future sense in the real epoch, a stranger's host token, phantom tokens, Q-tables,
    a hostile snapshot): nothing crashes or freezes, every rejection is counted, memory stays
    bounded, and the lockstep run's digest equals that of an undisturbed run."""
    from fleet.wire.transport import free_port

    common = ["--clock", "lockstep", "--agents", "4", "--obstacles", "60", "--duration", "80", "--seed", "3"]
    clean = fleet_run(*common, "--out", str(tmp_path / "clean"), "--no-dashboard")
    port = free_port()
    out = tmp_path / "fuzzed"
    p = spawn(
        fleet_cmd(
            "run",
            *common,
            "--listen",
            f"tcp/127.0.0.1:{port}",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-progress",
            "--agents-per-process",
            str(per_process),
        )
    )
    wait_until(lambda: series_rows(out) >= 2, 60, "the fleet to run")
    hosts = "h0,h2" if per_process == 2 else ""
    f = subprocess.run(
        module_cmd(
            "tests.integration.fuzzer",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--run",
            run_id,
            "--agents",
            "0,1,2,3",
            "--hosts",
            hosts,
            "--forge",
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert f.returncode == 0, f.stderr[-2000:]
    sent = json.loads(f.stdout)
    st = subprocess.run(
        fleet_cmd("status", "--connect", f"tcp/127.0.0.1:{port}", "--run", run_id, "--json"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    out_s, err = p.communicate(timeout=180)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["ticks"] == clean["ticks"] == 10_000 and s["restarts"] == 0
    assert s["lockstep_timeouts"] == 0, s  # nothing froze a learner
    assert s["digest"] == clean["digest"]  # the garbage and the forgeries changed nothing
    assert (s["collisions"], s["agents"], s["end"]) == (clean["collisions"], 4, "duration")
    # bounded: 100 forged Q-tables, 2M forged ids (held, the 50 large tables would be about 160 MB
    # more, the events' 2M distinct ids over 100 MB); the monitor's own growth under the fuzzer's
    # load reached 45 MB once (a full suite on 2 cores)
    assert s["rss_mb"]["monitor"] < clean["rss_mb"]["monitor"] + 60
    assert s["rejected_messages"] > 100 and clean["rejected_messages"] == 0
    if st.returncode == 0:  # the run may have ended already
        assert json.loads(st.stdout)["rejected_messages"] > 0
    for log in (out / "logs").iterdir():
        assert "Traceback" not in log.read_text(), log.name
    print(f"fuzz sent {sum(sent.values())} messages ({sent}); rejected {s['rejected_messages']}")


def test_a_killed_monitor_is_restarted_and_continues_the_same_files(tmp_path, run_id, spawn):
    out = tmp_path / "run"
    clean = fleet_run(
        "--clock",
        "lockstep",
        "--agents",
        "3",
        "--obstacles",
        "40",
        "--duration",
        "60",
        "--seed",
        "4",
        "--out",
        str(tmp_path / "clean"),
        "--no-dashboard",
    )
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "40",
            "--duration",
            "60",
            "--seed",
            "4",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-progress",
        )
    )
    wait_until(lambda: series_rows(out) >= 3, 60, "three seconds of series")
    mon = [pid for pid, cmd in procs_of(run_id) if "fleet.monitor.node" in cmd]
    assert len(mon) == 1
    os.kill(mon[0], signal.SIGKILL)
    out_s, err = p.communicate(timeout=180)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["restarts"] == 1 and s["ticks"] == 7500 and s["end"] == "duration"
    assert s["digest"] == clean["digest"]  # the learners and the world never noticed
    assert "resumed from" in (out / "logs" / "monitor.log").read_text()
    text = (out / "series.csv").read_text()
    assert text.endswith("\n")
    rows = list(csv.DictReader(text.splitlines()))
    assert [int(r["second"]) for r in rows] == list(range(60))  # one file, every second once, no torn line
    assert sum(int(r["collisions"]) for r in rows) == s["collisions"]
    # what the monitor missed while it was down is reported, and only that is missing
    assert s["events_missed"] > 0
    assert s["decisions"] < clean["decisions"]
    assert not (out / "monitor-state.json").exists()
    json.loads((out / "summary.json").read_text())


def test_a_killed_world_is_restarted_and_resumes_from_its_checkpoint(tmp_path, run_id, spawn):
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "40",
            "--duration",
            "120",
            "--seed",
            "4",
            "--checkpoint-every",
            "500",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-progress",
        )
    )
    wait_until(
        lambda: series_rows(out) >= 10 and (out / "world-state.msgpack").exists(), 60, "a world checkpoint"
    )
    world = [
        int(d.name)
        for d in Path("/proc").iterdir()
        if d.name.isdigit()
        and b"fleet.world.node" in _cmdline(d)
        and str(out / "config.json").encode() in _cmdline(d)
    ]
    assert len(world) == 1
    os.kill(world[0], signal.SIGKILL)
    out_s, err = p.communicate(timeout=180)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["restarts"] == 1 and s["ticks"] == 15_000 and s["end"] == "duration"
    log = (out / "logs" / "world.log").read_text()
    resumed = [line for line in log.splitlines() if "resumed from" in line]
    assert len(resumed) == 1 and "with 3 agents" in resumed[0]
    tick = int(resumed[0].split("at tick ")[1].split()[0])
    assert tick >= 1000 and tick % 500 == 0  # from its checkpoint, not from 0
    assert s["lockstep_timeouts"] == 0  # the agents reconnected by themselves
    rows = list(csv.DictReader((out / "series.csv").open()))
    assert [int(r["second"]) for r in rows] == list(range(120))  # replayed ticks counted once
    for i in range(3):
        assert "error" not in (out / "logs" / f"agent-{i}.log").read_text().lower()


def test_a_fleet_over_a_unix_socket(tmp_path, run_id):
    # issue 13, item 9: --listen unixsock-stream//PATH was mangled into host:port for the clients
    sock = tmp_path / "fleet.sock"
    s = fleet_run(
        "--clock",
        "lockstep",
        "--agents",
        "2",
        "--obstacles",
        "10",
        "--duration",
        "2",
        "--run",
        run_id,
        "--listen",
        f"unixsock-stream/{sock}",
        "--no-dashboard",
        "--out",
        str(tmp_path / "run"),
    )
    assert s["ticks"] == 250 and s["agents"] == 2


def test_a_plug_in_learner_runs_as_an_onboard_process(tmp_path, run_id, spawn):
    """`fleet agent --learner module:Class`: another learner over Zenoh, with its checkpoint, its
    reports (the summary's digest covers it) and its Q-table for the dashboard."""
    from fleet.agent.qtable import QTable
    from fleet.wire.keys import Keys
    from fleet.wire.messages import decode
    from fleet.wire.transport import free_port, make_config, open_session

    ep = f"tcp/127.0.0.1:{free_port()}"
    out, ck = tmp_path / "mon", tmp_path / "ck"
    world = spawn(
        fleet_cmd(
            "world",
            "--listen",
            ep,
            "--run",
            run_id,
            "--agents",
            "2",
            "--obstacles",
            "40",
            "--duration",
            "20",
            "--clock",
            "lockstep",
            "--out",
            str(tmp_path / "world"),
        )
    )
    spawn(module_cmd("fleet.monitor.node", "--connect", ep, "--run", run_id, "--out", str(out)))
    spawn(fleet_cmd("agent", "--connect", ep, "--run", run_id, "--id", "0", "--checkpoint-dir", str(ck)))
    plug = spawn(
        fleet_cmd(
            "agent",
            "--connect",
            ep,
            "--run",
            run_id,
            "--id",
            "1",
            "--checkpoint-dir",
            str(ck),
            "--learner",
            "tests.agent.plugin:Forgetful",
        )
    )
    wait_until(lambda: series_rows(out) >= 2, 60, "two seconds of the run")
    got = []
    with open_session(make_config("client", connect=[ep])) as s:  # what the dashboard's heatmap asks for
        k = Keys(run_id)
        sub = s.declare_subscriber(
            k.qtable(1), lambda smp: got.append(decode("qtable", smp.payload.to_bytes()))
        )
        t_end = time.monotonic() + 10
        while not got and time.monotonic() < t_end:
            s.put(k.qtable_request(1), b"")
            time.sleep(0.5)
        sub.undeclare()
    _, err = world.communicate(timeout=120)
    assert world.returncode == 0, err[-2000:]
    plug.communicate(timeout=30)
    assert got and got[0]["states"] == 500 and not any(got[0]["q"])  # its table, from its process
    forgetful, _ = QTable.load(ck / "agent-1.qtable")
    sarsa, _ = QTable.load(ck / "agent-0.qtable")
    assert not any(forgetful.q) and any(sarsa.q) and sum(forgetful.visits) > 1000
    wait_until(lambda: (out / "summary.json").exists(), 20, "the monitor's summary")
    s = json.loads((out / "summary.json").read_text())
    assert s["agents"] == 2 and s["digest"]


def test_fleet_run_hands_a_plug_in_to_its_learners_on_their_command_line(tmp_path, run_id, spawn):
    # `fleet run --learner module:Class`: every learner process is told on its own command line;
    # a learner process never imports a module a message names
    from fleet.agent.qtable import QTable
    from fleet.wire.transport import free_port

    out = tmp_path / "run"
    s = fleet_run(
        "--clock",
        "lockstep",
        "--agents",
        "2",
        "--obstacles",
        "20",
        "--duration",
        "3",
        "--run",
        run_id,
        "--learner",
        "tests.agent.plugin:Forgetful",
        "--no-dashboard",
        "--out",
        str(out),
    )
    assert s["ticks"] == 375 and s["agents"] == 2
    for i in range(2):
        q, _ = QTable.load(out / "qtables" / f"agent-{i}.qtable")
        assert not any(q.q) and sum(q.visits) > 100
    # a world that names a plug-in, an agent that was not told: it refuses, in one line
    ep = f"tcp/127.0.0.1:{free_port()}"
    spawn(
        fleet_cmd(
            "world",
            "--listen",
            ep,
            "--run",
            run_id + "b",
            "--agents",
            "1",
            "--obstacles",
            "10",
            "--duration",
            "5",
            "--clock",
            "lockstep",
            "--learner",
            "tests.agent.plugin:Forgetful",
            "--join-timeout",
            "20",
        )
    )
    agent = spawn(
        fleet_cmd(
            "agent",
            "--connect",
            ep,
            "--run",
            run_id + "b",
            "--id",
            "0",
            "--checkpoint-dir",
            str(tmp_path / "ck"),
        )
    )
    _, err = agent.communicate(timeout=60)
    assert agent.returncode == 2
    assert "loads a plug-in only from its own --learner" in err.strip().splitlines()[-1]
