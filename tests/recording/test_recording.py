"""Recordings (fleet.recording) and their playback (fleet.recording.replay), without Zenoh: a
file written and read back, one cut short, one of another schema, files that are not
recordings, and the player's timeline."""

import shutil

import msgpack
import pytest

pytest.importorskip("mcap")

from fleet.recording import RecordingError, kind_of, next_segment, open_recording  # noqa: E402
from fleet.recording.recorder import Recorder  # noqa: E402
from fleet.recording.replay import MAX_SPEED, REFUSED, Player, ReplayView  # noqa: E402
from fleet.wire.messages import encode  # noqa: E402


def _snap(tick, n=3):
    return encode(
        "snapshot",
        tick=tick,
        size=[200.0, 100.0],
        obstacles={
            "id": [0, 1],
            "xy": [[10.0, 10.0], [50.0, 50.0]],
            "r": [5.0, 5.0],
            "border": [True, False],
        },
        agents={
            "id": list(range(n)),
            "xy": [[float(tick % 200), float(i * 10)] for i in range(n)],
            "colour": ["#112233"] * n,
            "heading": [0.0] * n,
            "waiting": [False] * n,
            "colliding": [False] * n,
            "action": [0] * n,
            "reward": [1.0] * n,
            "misses": [0] * n,
        },
        paused=False,
    )


def _events(t, collided=()):
    return encode(
        "events",
        t=t,
        dec=[0, 1, 2],
        col=list(collided),
        ent=list(collided),
        left=[],
        mv=[0, 1, 2],
        step=1.0,
        rw=[1.0, 1.0, 1.0],
        late=0,
        miss=0,
        rej=0,
        obs=1,
        alive=3,
    )


def _table(t, value):
    return encode("checkpoint", t=t, approach="cardinal", states=16, q=[float(value)] * 64, visits=[t] * 16)


def write_run(path, ticks=500, every=12, bad=0, close=True, chunk=4096):
    rec = Recorder(path, "r1", 125.0, chunk_size=chunk)
    rec.put(
        "world/config",
        encode(
            "config",
            world={"tick_rate": 125.0, "agent_size": 10.0},
            learner={"approach": "cardinal"},
            clock="lockstep",
            run="r1",
            duration=max(4.0, ticks / 125),
        ),
        0,
    )
    for t in range(ticks):
        rec.put("world/events", _events(t, collided=[1] if t % 10 == 0 else []))
        if (t + 1) % every == 0:
            rec.put("world/snapshot", _snap(t + 1))
        if (t + 1) % 100 == 0:
            for aid in range(3):
                rec.put(f"agent/{aid}/checkpoint", _table(t + 1, t + 1 + aid))
                rec.put(
                    f"agent/{aid}/report",
                    encode(
                        "report",
                        steps=t + 1,
                        q="ab" * 32,
                        coverage=aid + 1,
                        rss=29.0,
                        final=False,
                        rej=0,
                        t=t + 1,
                    ),
                )
    rec.put("world/cmdlog", encode("cmdlog", t=250, cmd={"cmd": "pause"}, reply={"ok": True}))
    for _ in range(bad):
        rec.put("world/events", b"\x00not msgpack")
        rec.put("agent/0/report", encode("report", steps=1))  # a field missing
        rec.put("nowhere/at/all", b"")
    if close:
        return rec.close({"collisions": ticks // 10})
    return rec


def test_a_recording_reads_back_as_of_any_tick(tmp_path):
    figures = write_run(tmp_path / "run.mcap", bad=2)
    assert figures["messages"] > 500 and figures["rejected"] == 6 and figures["dropped"] == 0
    r = open_recording(tmp_path)
    assert (
        not r.warnings and r.summary == {"collisions": 50} and r.approach == "cardinal" and r.n_states == 16
    )
    assert r.snapshot_ticks[:3] == [12, 24, 36] and r.duration == pytest.approx(500 / 125)
    assert r.snapshot_at(30)["tick"] == 24 and r.snapshot_at(5)["tick"] == 12  # before the first: the first
    assert [t for t, _ in r.snapshots(100, 140)] == [108, 120, 132]
    tot = r.totals_at(100)
    assert tot["collisions"] == 10 and tot["distance"] == 300.0 and tot["alive"] == 3
    assert r.checkpoint_at(1, 250)["t"] == 200 and r.checkpoint_at(1, 250)["q"][0] == 201.0
    assert r.checkpoint_at(0, 99) is None
    assert r.reports_at(350)[2]["coverage"] == 3 and r.reports_at(350)[2]["t"] == 300
    assert r.commands == [(250, {"cmd": {"cmd": "pause"}, "reply": {"ok": True}})]
    chart = r.chart(375)
    assert [p[0] for p in chart] == [1.0, 2.0, 3.0] and chart[-1][1] == 38
    # a recording made before the contact and jam fields: none of them
    assert (tot["contacts"], tot["stuck_seconds"], tot["deadlocks"]) == (0, 0.0, 0) and chart[-1][6:] == [
        0,
        0,
        0,
    ]


def test_a_recording_s_contacts_stuck_carts_and_deadlocks_are_its_running_totals(tmp_path):
    rec = Recorder(tmp_path / "run.mcap", "r1", 125.0)
    for t in range(250):
        jam = {"blk": [0, 1], "dl": int(t == 200), "dlk": [0, 1]} if t >= 200 else {"blk": [0]}
        rec.put("world/events", encode("events", **{**msgpack.unpackb(_events(t)), **jam, "stk": [2]}))
    rec.put("world/snapshot", _snap(12))
    rec.close()
    r = open_recording(tmp_path)
    tot = r.totals_at(250)
    assert (tot["contacts"], tot["stuck_seconds"], tot["deadlocks"]) == (200 + 2 * 50, 2.0, 1)
    assert r.totals_at(200)["deadlocks"] == 0 and r.totals_at(201)["deadlocks"] == 1
    assert r.chart(250)[-1][6:] == [300, 2.0, 1]  # contacts, stuck cart-s, deadlocks
    frame = ReplayView(r).frame()["status"]
    assert {"contacts", "stuck_seconds", "deadlocks"} <= set(frame)


def test_a_file_cut_short_replays_up_to_its_last_complete_chunk(tmp_path):
    write_run(tmp_path / "whole" / "run.mcap", ticks=2000)
    data = (tmp_path / "whole" / "run.mcap").read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "run.mcap").write_bytes(data[: len(data) // 2])  # a crash half way
    said = []
    r = open_recording(tmp_path / "cut", say=said.append)
    assert r.warnings and "ends early" in r.warnings[0] and said and said[0].startswith("warning:")
    whole = open_recording(tmp_path / "whole")
    assert 0 < r.last_tick < whole.last_tick
    t = r.snapshot_ticks[len(r.snapshot_ticks) // 2]
    assert r.snapshot_at(t) == whole.snapshot_at(t)  # what it kept is the same
    assert r.totals_at(t) == whole.totals_at(t)


def test_a_recorder_killed_before_it_closed_leaves_a_readable_file(tmp_path):
    rec = write_run(tmp_path / "run.mcap", ticks=3000, close=False)
    rec._closing.set()
    rec._thread.join()
    rec._file.flush()  # what reached the disk, with no summary section (a SIGKILL)
    r = open_recording(tmp_path)
    assert r.warnings and r.snapshot_ticks and r.totals_at(10**6)["collisions"] > 0


def test_a_file_of_an_older_schema_replays_with_a_warning(tmp_path):
    import fleet.recording as recording

    path = tmp_path / "run.mcap"
    rec = Recorder(path, "old", 125.0)
    rec._w.add_metadata("fleet", {"format": "1", "schema": "0", "run": "old", "tick_rate": "125.0"})
    old = msgpack.packb({**msgpack.unpackb(_snap(12)), "v": 0}, use_bin_type=True)
    rec._write("world/snapshot", old, 12, 0)  # (tick given: the writer does not check it)
    rec._write("world/events", msgpack.packb({**msgpack.unpackb(_events(3)), "v": 0}), 3, 0)
    rec.close()
    # a reader of this schema reads the fields both know
    r = open_recording(path)
    assert any("schema 0" in w for w in r.warnings)
    assert r.snapshot_at(12)["agents"]["id"] == [0, 1, 2] and r.totals_at(4)["distance"] == 3.0
    assert recording.SCHEMA_VERSION == 1


def test_files_that_are_not_fleet_recordings_are_refused_in_one_line(tmp_path):
    from mcap.writer import Writer

    (tmp_path / "text.mcap").write_text("hello, not MCAP\n")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        open_recording(tmp_path / "text.mcap")
    with open(tmp_path / "other.mcap", "wb") as f:  # MCAP of another tool
        w = Writer(f)
        w.start(profile="ros2", library="x")
        ch = w.register_channel("/chatter", "json", 0)
        w.add_message(ch, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    with pytest.raises(RecordingError, match="not a fleet recording"):
        open_recording(tmp_path / "other.mcap")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="holds no recording"):
        open_recording(tmp_path / "empty")
    with pytest.raises(RecordingError, match="no such"):
        open_recording(tmp_path / "nowhere")


def test_a_restarted_monitor_records_a_second_segment_and_both_are_read(tmp_path):
    write_run(next_segment(tmp_path), ticks=300)
    assert next_segment(tmp_path).name == "run-2.mcap"
    rec = Recorder(next_segment(tmp_path), "r1", 125.0)
    for t in range(300, 600):
        rec.put("world/events", _events(t))
    rec.put("world/snapshot", _snap(600))
    rec.close()
    r = open_recording(tmp_path)
    assert len(r.paths) == 2 and r.snapshot_ticks[-1] == 600 and r.ticks[-1] == 599
    assert r.config["run"] == "r1"  # from the first segment


def test_topics_and_kinds():
    assert kind_of("world/events") == "events" and kind_of("agent/12/checkpoint") == "checkpoint"
    assert (
        kind_of("agent/x/report") is None
        and kind_of("agent/1/sense") is None
        and kind_of("world/command") is None
    )


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_player_plays_pauses_changes_speed_seeks_and_stops_at_the_end():
    c = FakeClock()
    p = Player(0.0, 10.0, c)
    assert p.position() == 0.0 and not p.playing
    p.play()
    c.t += 2.0
    assert p.position() == pytest.approx(2.0)
    p.set_speed(4.0)
    c.t += 1.0
    assert p.position() == pytest.approx(6.0)
    p.pause()
    c.t += 5.0
    assert p.position() == pytest.approx(6.0)
    p.seek(9.5)
    p.play()
    c.t += 10.0
    assert p.position() == 10.0 and not p.playing  # it stops at the end
    p.play()
    assert p.position() == 0.0 and p.playing  # and plays again from the start
    for bad in (0.1, MAX_SPEED * 2, float("nan"), "2"):
        with pytest.raises(ValueError):
            p.set_speed(bad)
    p.seek(-5)
    assert p.position() == 0.0


def test_the_replay_view_shows_the_run_as_of_the_player_s_time(tmp_path):
    write_run(tmp_path / "run.mcap")
    c = FakeClock()
    v = ReplayView(open_recording(tmp_path), clock=c)
    f = v.frame()
    assert f["mode"] == "replay" and f["world"]["tick"] == 12 and f["replay"]["end"] == pytest.approx(4.0)
    assert v.command({"cmd": "seek", "t": 2.0})["ok"]
    f = v.frame()
    assert f["status"]["tick"] == 250 and f["world"]["tick"] == 240 and f["status"]["collisions"] == 25
    assert len(f["chart"]) == 2 and set(f["trails"]) == {"0", "1", "2"} and len(f["trails"]["0"]) > 10
    assert f["reports"]["1"]["steps"] == 200
    q = v.qtable(2)
    assert q["tick"] == 200 and q["q"][0] == 202.0 and q["states"] == 16
    assert v.command({"cmd": "step"})["result"]["tick"] == 252  # the next frame, paused
    assert v.command({"cmd": "speed", "speed": 16})["ok"] and v.command({"cmd": "play"})["result"]["playing"]
    c.t += 0.1
    assert v.frame()["status"]["tick"] == 252 + 200  # 1.6 simulated seconds later
    for cmd in ("add_obstacle", "remove_obstacle", "resize", "stop"):
        assert v.command({"cmd": cmd, "x": 1, "y": 1}) == {"ok": False, "error": REFUSED}
    assert not v.command({"cmd": "speed", "speed": 100})["ok"]
    assert not v.command({"cmd": "jump"})["ok"]
    assert v.qtable(7) is None


def test_copying_a_run_directory_keeps_its_recording_readable(tmp_path):
    write_run(tmp_path / "a" / "run.mcap")
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    assert open_recording(tmp_path / "b").snapshot_at(100)["tick"] == 96


def test_a_forged_snapshot_in_a_file_is_skipped_and_counted(tmp_path):
    rec = Recorder(tmp_path / "run.mcap", "r1", 125.0)
    rec.put("world/snapshot", _snap(12))
    bad = msgpack.unpackb(_snap(24))
    bad["agents"]["colour"] = ["javascript:alert(1)"] * 3  # not #rrggbb: the page never sees it
    rec._write("world/snapshot", msgpack.packb(bad), 24, 0)  # (the writer was told its tick)
    for t in range(30):
        rec.put("world/events", _events(t))
    rec.close()
    r = open_recording(tmp_path)
    assert r.snapshot_at(30)["tick"] == 12 and r.rejected == 1
    assert r.snapshot_at(30)["tick"] == 12 and r.rejected == 1  # counted once


def test_the_in_process_recorder_encodes_a_tick_s_events_as_a_zenoh_world_does():
    from fleet.recording.recorder import events_from_row
    from fleet.wire.messages import decode
    from fleet.wire.world_config import WorldConfig
    from fleet.world.outbox import events_message, events_row, obstacle_count
    from fleet.world.sim import World

    w = World(WorldConfig(seed=3, n_agents=6, n_obstacles=20))
    for _ in range(3):
        ev = w.step({a: 1 for a in w.ids})
        decisions = {a: (1, -0.5 * a) for a in ev.decided[:-1]}  # one decider without a reward
        row = events_row(ev, decisions, obstacle_count(w))
        piped = msgpack.unpackb(msgpack.packb(row, use_bin_type=True), raw=False)  # as the pipe carries it
        assert events_from_row(piped) == events_message(ev, decisions, obs=obstacle_count(w))
    assert events_from_row(row[:11]) == events_message(ev, decisions, obs=obstacle_count(w))  # (no jams)
    # a crowd under contact block, its contacts and jams too (stuck after 1 tick: 1 / 125 s)
    w = World(WorldConfig(seed=3, n_agents=80, n_obstacles=20, contact="block", stuck_s=0.008))
    seen = set()
    for _ in range(40):
        w.sense()
        ev = w.step({a: 0 for a in w.ids})
        row = events_row(ev, {}, obstacle_count(w))
        piped = msgpack.unpackb(msgpack.packb(row, use_bin_type=True), raw=False)
        assert events_from_row(piped) == events_message(ev, {}, obs=obstacle_count(w))
        seen |= set(decode("events", events_from_row(piped))) & {"blk", "dl", "dlk"}
    assert seen == {"blk", "dl", "dlk"}


def test_a_flood_of_made_up_agents_cannot_break_the_file(tmp_path, monkeypatch):
    import fleet.recording.recorder as recorder

    monkeypatch.setattr(recorder, "MAX_CHANNELS", 64)  # (the real cap, 16,384, the same way: quicker)
    from fleet.wire.messages import encode

    path = tmp_path / "run.mcap"
    rec = Recorder(path, "flood", 125.0)
    rec.put("world/snapshot", _snap(12))
    report = encode("report", t=5, steps=1, q="0" * 64, coverage=1, rss=1.0, final=False, rej=0)
    for aid in range(5_000):  # well-formed reports of ids outside any run
        rec.put(f"agent/{aid}/report", report)
    fig = rec.close({"run": "flood"})
    assert "error" not in fig and fig["messages"] == 64 and fig["rejected"] == 5_001 - 64
    r = open_recording(tmp_path)  # indexed and whole: it reads back
    assert r.snapshot_at(12) is not None
