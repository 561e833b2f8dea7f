"""Record and replay with real processes: a Zenoh fleet recorded by its monitor replays the poses
of a fresh run, a recording of learner hosts keeps each learner's reports, `fleet video` writes
duration x fps frames, `fleet world --record` records a spread fleet, a monitor killed mid-run
leaves a file that still replays, and files that are not recordings are refused in one line."""

import json
import os
import signal
import subprocess

import pytest

from tests.integration.conftest import fleet_cmd, procs_of, series_rows, wait_until

pytest.importorskip("mcap")
pytestmark = pytest.mark.process


def _run(*args, timeout=180):
    r = subprocess.run(
        fleet_cmd("run", "--json", "--no-progress", "--no-dashboard", *args),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)


def fresh_world(spec_world, learner_conf, ticks):
    """A fresh run of the same seed and options, stepped ``ticks`` ticks as both runners step it."""
    from fleet.agent.learner import build_learner
    from fleet.world.sim import World

    w = World(spec_world)
    learners = {aid: build_learner(spec_world.to_dict(), learner_conf, aid) for aid in w.ids}
    for _ in range(ticks):
        sensing = w.sense()
        w.step(
            {
                aid: learners[aid].step(b, d).action
                for aid, b, d in zip(sensing.ids, sensing.bearings, sensing.distances)
            }
        )
    return w


def test_a_recorded_fleet_replays_the_poses_of_a_fresh_run(tmp_path, run_id):
    from fleet.recording import open_recording
    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.world_config import WorldConfig

    opts = ("--clock", "lockstep", "--agents", "4", "--obstacles", "40", "--duration", "6", "--seed", "3")
    z = _run(*opts, "--record", "--run", run_id, "--out", str(tmp_path / "zenoh"))
    i = _run(*opts, "--record", "--transport", "inproc", "--out", str(tmp_path / "inproc"))
    assert z["digest"] == i["digest"] and z["recording"]["messages"] > 700 and z["recording"]["rejected"] == 0
    rz, ri = open_recording(tmp_path / "zenoh"), open_recording(tmp_path / "inproc")
    assert not rz.warnings and rz.summary["digest"] == z["digest"] and rz.done["t"] == 750
    cfg = WorldConfig(n_agents=4, n_obstacles=40, seed=3)
    for k in (rz.snapshot_ticks[0], rz.snapshot_ticks[len(rz.snapshot_ticks) // 2], rz.snapshot_ticks[-1]):
        want = fresh_world(cfg, LearnerConfig(), k).snapshot()["agents"]
        for rec in (rz, ri):
            got = rec.snapshot_at(k)
            assert got["tick"] == k
            assert got["agents"]["xy"] == want["xy"] and got["agents"]["heading"] == want["heading"]
    # the Q-tables as of the end, from the agents' own checkpoints over Zenoh
    from fleet.agent.qtable import QTable

    for aid in range(4):
        q, _ = QTable.load(tmp_path / "zenoh" / "qtables" / f"agent-{aid}.qtable")
        assert rz.checkpoint_at(aid, 750)["q"] == list(q.q)
    assert rz.totals_at(750)["collisions"] == z["collisions"]

    # fleet video: duration x fps frames, decoded
    import imageio_ffmpeg

    r = subprocess.run(
        fleet_cmd("video", str(tmp_path / "zenoh"), "--out", str(tmp_path / "all.mp4"), "--json"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout)["frames"] == 150 and "video: frame 150 of 150" in r.stderr
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "all.mp4"))[0] == 6 * 25
    r = subprocess.run(
        fleet_cmd(
            "video",
            str(tmp_path / "inproc" / "run.mcap"),
            "--out",
            str(tmp_path / "part.mp4"),
            "--fps",
            "10",
            "--from",
            "1.5",
            "--to",
            "5.5",
            "--scale",
            "0.5",
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "part.mp4"))[0] == 40


def test_a_recording_of_learner_hosts_keeps_one_report_per_learner(tmp_path, run_id):
    # a host sends its learners' reports together (hreport); the recording keeps each learner's
    # own, and the last one carries the digest of the table the learner ended with
    from fleet.agent.qtable import QTable
    from fleet.recording import open_recording

    z = _run(
        "--clock",
        "lockstep",
        "--agents",
        "4",
        "--agents-per-process",
        "2",
        "--obstacles",
        "40",
        "--duration",
        "3",
        "--seed",
        "3",
        "--record",
        "--run",
        run_id,
        "--out",
        str(tmp_path / "run"),
    )
    assert z["recording"]["rejected"] == 0 and z["agents"] == 4
    r = open_recording(tmp_path / "run")
    assert not r.warnings and sorted(r.reports) == [0, 1, 2, 3]
    last = r.reports_at(10**9)
    for aid in range(4):
        q, _ = QTable.load(tmp_path / "run" / "qtables" / f"agent-{aid}.qtable")
        assert last[aid]["final"] and last[aid]["q"] == q.digest().hex() and last[aid]["steps"] > 0


def test_bad_recordings_and_options_are_one_line_and_exit_2(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"PK\x03\x04 a zip, say")
    (tmp_path / "run").mkdir()
    cases = [
        (("replay", str(tmp_path / "junk.mcap")), "not an MCAP file"),
        (("video", str(tmp_path / "junk.mcap"), "--out", str(tmp_path / "x.mp4")), "not an MCAP file"),
        (("replay", str(tmp_path / "run")), "holds no recording"),
        (("video", str(tmp_path / "run"), "--out", str(tmp_path / "x.mp4"), "--fps", "0"), "--fps"),
        (("replay", str(tmp_path / "run"), "--dashboard-token", "short"), "16 characters"),
    ]
    for args, words in cases:
        r = subprocess.run(fleet_cmd(*args), capture_output=True, text=True, timeout=60)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and words in lines[-1] and "Traceback" not in r.stderr, (args, r.stderr)


def test_fleet_world_record_records_a_spread_fleet(tmp_path, run_id, spawn):
    from fleet.recording import open_recording
    from fleet.wire.transport import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "world"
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
            "20",
            "--duration",
            "4",
            "--clock",
            "lockstep",
            "--record",
            "--out",
            str(out),
            "--json",
        )
    )
    for aid in range(2):
        spawn(
            fleet_cmd(
                "agent",
                "--connect",
                ep,
                "--run",
                run_id,
                "--id",
                str(aid),
                "--checkpoint-dir",
                str(tmp_path / "ck"),
            )
        )
    o, err = world.communicate(timeout=120)
    assert world.returncode == 0, err[-2000:]
    assert json.loads(o)["t"] == 500
    r = open_recording(out)
    assert (
        not r.warnings
        and r.done["t"] == 500
        and sorted(r.checkpoints) == [0, 1]
        and r.summary["ticks"] == 500
    )
    assert r.snapshot_ticks[0] <= 12  # from the first tick on
    assert not [c for _, c in procs_of(run_id) if "fleet.monitor.node" in c]  # its recorder is gone too


def test_a_monitor_killed_mid_run_leaves_a_recording_that_replays(tmp_path, run_id):
    from fleet.recording import open_recording

    out = tmp_path / "run"
    p = subprocess.Popen(
        fleet_cmd(
            "run",
            "--json",
            "--no-progress",
            "--no-dashboard",
            "--clock",
            "lockstep",
            "--agents",
            "3",
            "--obstacles",
            "30",
            "--duration",
            "40",
            "--record",
            "--run",
            run_id,
            "--out",
            str(out),
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until(
            lambda: series_rows(out) >= 8 and (out / "run.mcap").stat().st_size > 100_000,
            90,
            "some seconds recorded",
        )
        mon = [pid for pid, c in procs_of(run_id) if "fleet.monitor.node" in c]
        assert len(mon) == 1
        os.kill(mon[0], signal.SIGKILL)
        o, err = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err[-2000:]
    s = json.loads(o)
    assert s["restarts"] == 1 and s["ticks"] == 5000
    r = open_recording(out)
    assert [x.name for x in r.paths] == ["run.mcap", "run-2.mcap"]
    assert any("run.mcap ends early" in w for w in r.warnings)
    assert r.snapshot_ticks[-1] == 4992 and r.last_tick == 5000 and r.snapshot_at(1000)["tick"] <= 1000
    r2 = subprocess.run(
        fleet_cmd(
            "video",
            str(out),
            "--out",
            str(tmp_path / "v.mp4"),
            "--fps",
            "2",
            "--scale",
            "0.25",
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r2.returncode == 0 and "warning: run.mcap ends early" in r2.stderr, r2.stderr[-2000:]


@pytest.mark.timeout(400)
def test_a_recorded_run_flooded_on_every_key_still_writes_its_summary_and_an_indexed_recording(
    tmp_path, run_id, spawn
):
    # round three's hostile pass: 90,000 made-up agents' reports and checkpoints made the recorder
    # open more than 65,535 channels and crash at close (no summary, an unindexed file); then
    # garbage and forgeries on every key the fleet's processes hear
    from fleet.recording import open_recording
    from fleet.recording.segment import Segment
    from fleet.wire.transport import free_port
    from tests.integration.conftest import module_cmd

    port = free_port()
    out = tmp_path / "run"
    p = spawn(
        fleet_cmd(
            "run",
            "--clock",
            "lockstep",
            "--agents",
            "4",
            "--obstacles",
            "40",
            "--duration",
            "60",
            "--seed",
            "3",
            "--record",
            "--listen",
            f"tcp/127.0.0.1:{port}",
            "--run",
            run_id,
            "--out",
            str(out),
            "--json",
            "--no-progress",
            "--no-dashboard",
        )
    )
    wait_until(lambda: series_rows(out) >= 2, 60, "the fleet to run")
    ep = ["--connect", f"tcp/127.0.0.1:{port}", "--run", run_id]
    flood = subprocess.run(
        module_cmd("tests.integration.flooder", *ep, "--ids", "90000"),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert flood.returncode == 0, flood.stderr[-2000:]
    fuzz = subprocess.run(
        module_cmd("tests.integration.fuzzer", *ep, "--agents", "0,1,2,3", "--hosts", "", "--forge"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert fuzz.returncode == 0, fuzz.stderr[-2000:]
    out_s, err = p.communicate(timeout=240)
    assert p.returncode == 0, err[-2000:]
    s = json.loads(out_s)
    assert s["ticks"] == 7500 and json.loads((out / "summary.json").read_text())["digest"] == s["digest"]
    rec = s["recording"]
    assert rec["rejected"] > 0 and "error" not in rec, rec  # the flood refused and counted, the file closed
    seg = Segment(out / "run.mcap").open()
    try:
        assert seg.complete  # indexed: its summary section is there
    finally:
        seg.close()
    r = open_recording(out)
    assert len(r.ticks) == 7500, (len(r.ticks), rec)
    assert r.done is not None, (rec, r.rejected, r.warnings)
    assert all("past the run's end" in w for w in r.warnings), r.warnings  # the fuzzer's far-future forgeries
    print(
        f"flood: {json.loads(flood.stdout)['sent']:,} messages; fuzz: {fuzz.stdout.strip()}; recording: {rec}"
    )
