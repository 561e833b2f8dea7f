"""The world's outgoing messages (world/outbox.py): what `encode` would give, built faster."""

import msgpack

from fleet.wire.messages import decode, encode
from fleet.wire.world_config import WorldConfig
from fleet.world.commands import apply_command
from fleet.world.outbox import cmdlog_message, events_message, obstacle_count, snapshot_message
from fleet.world.sim import World


def _plain(world, last, misses=None, paused=False):
    snap = world.snapshot()
    ids = snap["agents"]["id"]
    snap["agents"]["action"] = [last.get(a, (None, None))[0] for a in ids]
    snap["agents"]["reward"] = [last.get(a, (None, None))[1] for a in ids]
    snap["agents"]["misses"] = [(misses or {}).get(a, 0) for a in ids]
    snap["paused"] = paused
    return encode("snapshot", **snap)


def test_a_snapshot_is_the_message_encode_gives_and_follows_the_obstacles():
    w = World(WorldConfig(n_agents=4, n_obstacles=20, seed=2))
    w.sense()
    ev = w.step({})
    last = {a: (1, 2.5) for a in ev.decided}
    for _ in range(2):  # (the second time from the cached obstacles)
        assert msgpack.unpackb(snapshot_message(w, last, {0: 3}, True)) == msgpack.unpackb(
            _plain(w, last, {0: 3}, True)
        )
    n = obstacle_count(w)
    reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": 300.0, "y": 300.0})
    assert reply["ok"] and obstacle_count(w) == n + 1
    got = decode("snapshot", snapshot_message(w, last))
    assert len(got["obstacles"]["id"]) == len(w.obs_r) and got["paused"] is False
    assert msgpack.unpackb(snapshot_message(w, last)) == msgpack.unpackb(_plain(w, last))
    m = decode("events", events_message(ev, last, obs=obstacle_count(w), epoch=3))
    assert m["obs"] == n + 1 and m["e"] == 3 and m["rw"] == [2.5] * len(ev.decided)
    log = decode("cmdlog", cmdlog_message(7, {"cmd": "pause", "v": 1, "k": "command"}, {"ok": True, "v": 1}))
    assert log == {**log, "t": 7, "cmd": {"cmd": "pause"}, "reply": {"ok": True}}
