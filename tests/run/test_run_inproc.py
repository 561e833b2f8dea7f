"""`fleet run --transport inproc`: the summary, the run directory, determinism, exit codes."""

import csv
import dataclasses
import json
import subprocess
import sys

import pytest

from fleet.agent.qtable import QTable
from fleet.monitor.summary import SUMMARY_KEYS
from fleet.run.inproc import run_inproc
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

INTERFACE_KEYS = set(SUMMARY_KEYS)


def fleet(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.slow  # (the whole command line, end to end: seconds)
def test_acceptance_command_prints_every_interface_key(tmp_path):
    r = fleet(
        "run",
        "--transport",
        "inproc",
        "--clock",
        "lockstep",
        "--agents",
        "25",
        "--obstacles",
        "250",
        "--duration",
        "60",
        "--seed",
        "1",
        "--json",
        "--out",
        str(tmp_path),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert INTERFACE_KEYS <= set(s)
    assert set(s["rss_mb"]) == {"world", "monitor", "agent_max"}
    assert s["ticks"] == 7500 and s["sim_seconds"] == 60 and s["agents"] == 25 and s["obstacles"] == 250
    assert s["processes"] == 1 and len(s["digest"]) == 64
    assert s["collisions_per_distance"] == pytest.approx(s["collisions"] / s["distance"], rel=1e-5)
    # the run directory
    assert json.loads((tmp_path / "summary.json").read_text())["digest"] == s["digest"]
    rows = list(csv.DictReader((tmp_path / "series.csv").open()))
    assert len(rows) == 60 and [int(r["second"]) for r in rows] == list(range(60))
    assert sum(int(r["collisions"]) for r in rows) == s["collisions"]
    assert sum(int(r["leaves"]) for r in rows) == s["leaves"]
    agents = list(csv.DictReader((tmp_path / "agents.csv").open()))
    assert len(agents) == 25 and sum(int(a["collisions"]) for a in agents) == s["collisions"]
    tables = sorted(p.name for p in (tmp_path / "qtables").iterdir())
    assert len(tables) == 25
    q, meta = QTable.load(tmp_path / "qtables" / "agent-0.qtable", "angle-distance", 500)
    assert meta["tick"] == 7500 and q.coverage() > 0
    assert "ticks/s" in r.stderr  # progress went to stderr, stdout is only the JSON


def spec(tmp_path, name, **kw):
    world = WorldConfig(**{"n_agents": 8, "n_obstacles": 80, "seed": 4, **kw.pop("world", {})})
    return RunSpec(
        world=world,
        learner=LearnerConfig(**kw.pop("learner", {})),
        duration=kw.pop("duration", 8),
        clock="lockstep",
        transport="inproc",
        out=tmp_path / name,
        **kw,
    )


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_same_seed_same_digest_other_seed_other(tmp_path, approach):
    la = {"approach": approach}
    a = run_inproc(spec(tmp_path, "a", learner=la), progress=False)
    b = run_inproc(spec(tmp_path, "b", learner=la), progress=False)
    c = run_inproc(spec(tmp_path, "c", learner=la, world={"seed": 5}), progress=False)
    assert (
        a["digest"] == b["digest"] and a["collisions"] == b["collisions"] and a["distance"] == b["distance"]
    )
    assert a["digest"] != c["digest"]


def test_resume_from_saved_qtables(tmp_path):
    first = run_inproc(spec(tmp_path, "first"), progress=False)
    assert first["ticks"] == 1000
    resumed = run_inproc(spec(tmp_path, "again", qtables_in=tmp_path / "first" / "qtables"), progress=False)
    fresh = run_inproc(spec(tmp_path, "fresh"), progress=False)
    assert resumed["digest"] != fresh["digest"]  # the loaded tables changed what happened
    q0, _ = QTable.load(tmp_path / "first" / "qtables" / "agent-0.qtable")
    q1, _ = QTable.load(tmp_path / "again" / "qtables" / "agent-0.qtable")
    again0 = next(r for r in csv.DictReader((tmp_path / "again" / "agents.csv").open()) if r["agent"] == "0")
    assert sum(q1.visits) == sum(q0.visits) + int(again0["decisions"])  # it went on counting


def test_realtime_clock_paces_ticks(tmp_path):
    rt = dataclasses.replace(spec(tmp_path, "rt", duration=1.0, world={"tick_rate": 50}), clock="realtime")
    s = run_inproc(rt, progress=False)
    assert s["ticks"] == 50 and s["wall_seconds"] >= 0.95


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--agents", "-1"], "n_agents"),
        (["--size", "0x0"], "size"),
        (["--size", "wide"], "size"),
        (["--approach", "polar"], "--approach"),
        (["--tick-rate", "0"], "tick_rate"),
        (["--exploration", "1.5"], "exploration"),
        (["--duration", "-5"], "duration"),
        (["--run", "bad id!"], "run id"),
        (["--clock", "sometimes"], "--clock"),
        (["--qtables", "/nonexistent/dir"], "does not exist"),
        (["--agents-per-process", "0"], "--agents-per-process"),
        (["--agents", "0"], "--agents"),
        (["--port", "99999"], "--port"),
        (["--agent-timeout", "0"], "--agent-timeout"),
        (["--obstacles", "-3"], "n_obstacles"),
        (["--speed", "0"], "speed"),
        (["--sensor-range", "0"], "sensor_range"),
        (["--zenoh-config", "/dev/null"], "needs --transport zenoh"),
    ],
    ids=lambda a: " ".join(a) if isinstance(a, list) else a,
)
def test_bad_options_exit_2_with_one_line(args, msg):
    r = fleet("run", "--transport", "inproc", "--duration", "1", *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fleet: error:") and msg in lines[0], r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("content,msg", [(None, "does not exist"), ("{transport: [", "is invalid")])
def test_bad_zenoh_config_file_exits_2_before_any_process_starts(tmp_path, content, msg):
    path = tmp_path / "zenoh.json5"
    if content is not None:
        path.write_text(content)
    r = fleet("run", "--duration", "1", "--zenoh-config", str(path), "--out", str(tmp_path / "run"))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and msg in lines[0], r.stderr
    assert not (tmp_path / "run").exists()  # refused before the fleet was spawned


@pytest.mark.parametrize("transport", ["inproc", "zenoh"])
@pytest.mark.parametrize("bad", ["corrupt", "wrong-shape"])
def test_a_bad_initial_table_exits_2_before_anything_starts(tmp_path, transport, bad):
    # issue 13, item 7: the agent exited 2, was restarted without its table, learnt from zeros
    # and the run exited 0
    from fleet.agent.qtable import QTable

    tables = tmp_path / "tables"
    tables.mkdir()
    if bad == "corrupt":
        (tables / "agent-3.qtable").write_bytes(b"not msgpack at all \xff\xfe")
    else:
        QTable(16).save(tables / "agent-3.qtable", "cardinal")  # a cardinal table for an angle-distance run
    r = fleet(
        "run",
        "--transport",
        transport,
        "--duration",
        "1",
        "--qtables",
        str(tables),
        "--out",
        str(tmp_path / "o"),
    )
    assert r.returncode == 2 and "agent-3.qtable" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "logs").exists()  # no process was started


@pytest.mark.parametrize("contact", ["pass", "block"])
@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_batch_learners_in_process_give_the_same_run(tmp_path, approach, contact):
    # from BATCH_MIN learners on the runner steps them with numpy: the same run, bit for bit
    # (under contact block with the bumpers' contact rewards too)
    la = {"approach": approach}
    kw = {
        "world": {"n_agents": 40, "n_obstacles": 200, "contact": contact},
        "learner": la,
        "duration": 6,
        "checkpoint_every": 300,
    }
    scalar = run_inproc(spec(tmp_path, "scalar", **kw), progress=False, batch="off")
    auto = run_inproc(spec(tmp_path, "auto", **kw), progress=False)
    assert scalar["digest"] == auto["digest"]
    for key in ("collisions", "leaves", "distance", "negative_rewards", "mean_reward"):
        assert scalar[key] == auto[key], key
    for aid in (0, 17, 39):
        a = QTable.load(tmp_path / "scalar" / "qtables" / f"agent-{aid}.qtable", approach)[0]
        b = QTable.load(tmp_path / "auto" / "qtables" / f"agent-{aid}.qtable", approach)[0]
        assert a.q == b.q and a.visits == b.visits and a.coverage() > 0


def test_batch_on_where_no_batch_learner_exists_is_one_line(tmp_path):
    r = fleet(
        "run",
        "--transport",
        "inproc",
        "--clock",
        "lockstep",
        "--agents",
        "4",
        "--duration",
        "1",
        "--learner",
        "q-learning",
        "--batch",
        "on",
        "--out",
        str(tmp_path / "r"),
    )
    assert r.returncode == 2 and "--batch on: no batch learners for q-learning" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "r").exists()


def test_a_config_file_sets_options_by_name_and_the_command_line_wins(tmp_path, capsys):
    # fleet run --config FILE: a TOML file of the same option names; what the command line
    # gives overrides it
    import json

    import pytest

    from fleet.cli.main import main

    cfg = tmp_path / "fleet.toml"
    cfg.write_text(
        'agents = 3\nobstacles = 20\nduration = 2.0\napproach = "cardinal"\ntransport = "inproc"\n'
        "progress = false\nseed = 5\n"
    )
    with pytest.raises(SystemExit) as e:
        main(["run", "--config", str(cfg), "--agents", "4", "--json", "--out", str(tmp_path / "r")])
    assert e.value.code == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["agents"], s["approach"], s["ticks"], s["seed"], s["transport"]) == (
        4,
        "cardinal",
        250,
        5,
        "inproc",
    )


def test_contacts_stuck_carts_and_deadlocks_reach_the_summary_and_the_run_s_files(tmp_path):
    # a crowd under contact block, with a short stuck_s: its figures in the summary, series.csv
    # (each second's) and agents.csv (each agent's), every one finite; none under pass
    import math

    from fleet.monitor.summary import JAM_KEYS

    block = run_inproc(
        spec(tmp_path, "block", world={"n_agents": 40, "contact": "block", "stuck_s": 0.2}), progress=False
    )
    assert block["contacts"] > 0 and all(math.isfinite(block[k]) for k in JAM_KEYS)
    rows = list(csv.DictReader((tmp_path / "block" / "series.csv").open()))
    assert sum(int(r["contacts"]) for r in rows) == block["contacts"]
    assert sum(int(r["deadlocks"]) for r in rows) == block["deadlocks"]
    assert sum(float(r["deadlocked_seconds"]) for r in rows) == pytest.approx(block["deadlocked_seconds"])
    agents = list(csv.DictReader((tmp_path / "block" / "agents.csv").open()))
    assert sum(int(a["contacts"]) for a in agents) == block["contacts"]
    assert json.loads((tmp_path / "block" / "config.json").read_text())["world"]["stuck_s"] == 0.2
    free = run_inproc(spec(tmp_path, "pass", world={"n_agents": 40}), progress=False)
    assert (free["contacts"], free["deadlocks"], free["deadlocked_seconds"]) == (0, 0, 0.0)
    assert free["stuck_seconds"] == 0.0  # (no scenario: no cart has a task)


def test_stuck_after_is_an_option_and_a_setting_of_the_config_file(tmp_path, capsys):
    from fleet.cli.main import main

    cfg = tmp_path / "fleet.toml"
    cfg.write_text('agents = 3\nobstacles = 20\nduration = 1.0\ntransport = "inproc"\nstuck-after = 2.5\n')
    with pytest.raises(SystemExit) as e:
        main(["run", "--config", str(cfg), "--json", "--no-progress", "--out", str(tmp_path / "r")])
    assert e.value.code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["deadlocks"] == 0 and s["contacts"] == 0
    assert json.loads((tmp_path / "r" / "config.json").read_text())["world"]["stuck_s"] == 2.5
    with pytest.raises(SystemExit) as e:
        main(["run", "--transport", "inproc", "--stuck-after", "0", "--out", str(tmp_path / "bad")])
    assert e.value.code == 2 and "stuck_s must be in" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, contact",
    [
        (["--scenario", "hall", "--agents", "2"], "block"),
        (["--scenario", "hall", "--agents", "2", "--contact", "pass"], "pass"),
        (["--agents", "2", "--obstacles", "5"], "pass"),
        (["--agents", "2", "--obstacles", "5", "--contact", "block"], "block"),
    ],
)
def test_a_scenario_s_carts_are_solid_unless_the_command_line_says_pass(tmp_path, capsys, args, contact):
    """Issue 47: ``--contact`` given wins; else a scenario's (block), else the paper's (pass)."""
    from fleet.cli.main import main

    out = tmp_path / "r"
    with pytest.raises(SystemExit) as e:
        main(
            [
                "run",
                *args,
                "--duration",
                "0.2",
                "--transport",
                "inproc",
                "--no-progress",
                "--json",
                "--out",
                str(out),
            ]
        )
    assert e.value.code == 0
    capsys.readouterr()
    assert json.loads((out / "config.json").read_text())["world"]["contact"] == contact


@pytest.mark.parametrize(
    "args, agents, learner",
    [
        ([], 8, "reactive"),  # the scenario's own fleet, and the design that delivers
        (["--goal"], 8, "sarsa"),
        (["--agents", "3", "--learner", "q-learning", "--goal"], 3, "q-learning"),
    ],
)
def test_a_scenario_run_without_options_is_its_own_fleet_of_the_design_that_delivers(
    tmp_path, capsys, args, agents, learner
):
    """Issue 48, item 5: `fleet run --scenario hall` runs the hall's 8 carts with the reactive
    controller, and its human summary leads with the bags."""
    from fleet.cli.main import main

    out = tmp_path / "r"
    with pytest.raises(SystemExit) as e:
        main(
            ["run", "--scenario", "hall", *args, "--duration", "30", "--transport", "inproc"]
            + ["--clock", "lockstep", "--no-progress", "--out", str(out)]
        )
    assert e.value.code == 0
    text = capsys.readouterr().out.splitlines()
    world = json.loads((out / "config.json").read_text())
    assert (world["world"]["n_agents"], world["learner"]["learner"]) == (agents, learner)
    assert text[1].startswith("  bags delivered ") and " an hour)  waiting " in text[1]
    if learner == "reactive":
        assert text[0].split()[2] == "reactive" and int(text[1].split()[2]) > 0  # it delivers


def test_the_reactive_controller_delivers_on_the_ladder_s_first_rungs(tmp_path, capsys):
    """The learning ladder's references (issue 48): on L0 (a lane) and L1 (the lane among 100
    obstacles) the reactive controller, the scenario's default design, delivers under block."""
    from fleet.cli.main import main

    got = {}
    for name in ("lane", "lane-obstacles"):
        out = tmp_path / name
        with pytest.raises(SystemExit) as e:
            main(
                ["run", "--scenario", name, "--duration", "120", "--transport", "inproc", "--clock"]
                + ["lockstep", "--no-progress", "--json", "--out", str(out)]
            )
        assert e.value.code == 0
        s = json.loads(capsys.readouterr().out)
        assert s["agents"] == 1 and s["learner"] == "reactive" and s["leaves"] == 0
        got[name] = s["bags"]["delivered"]
    # one cart, 800 px a round trip: about 19 bags in 120 s at most; the obstacles cost some
    assert got["lane"] >= 15 and got["lane-obstacles"] >= 8, got
