"""The roster (membership and routing), commands and the world checkpoint, without Zenoh."""

import math

import msgpack
import numpy as np
import pytest

from fleet.wire.errors import ConfigError
from fleet.wire.keys import Keys
from fleet.wire.messages import decode, f64_list
from fleet.wire.world_config import WorldConfig
from fleet.world import checkpoint
from fleet.world.commands import apply_command
from fleet.world.gate import TickGate
from fleet.world.roster import Roster
from fleet.world.sim import World


class Pub:
    def __init__(self, key, log):
        self.key, self.log, self.sent, self.closed = key, log, [], False
        log.append(("declare", key))

    def put(self, data):
        self.sent.append(data)

    def undeclare(self):
        self.closed = True
        self.log.append(("undeclare", self.key))


def roster():
    log = []
    return Roster(Keys("r1"), lambda key: Pub(key, log)), log


def test_tokens_make_agents_alive_and_the_loop_adds_them():
    r, log = roster()
    w = World(WorldConfig(n_obstacles=0, border=False), agent_ids=[])
    assert r.token(0, None, True) and r.token(1, "h1", True) and r.token(2, "h1", True)
    assert r.alive_now() == {0, 1, 2} and r.carrier_of(1) == "h1" and r.hosted_by("h1") == {1, 2}
    assert w.ids == []  # the World changes only in the loop
    assert [r.apply(w, a, True, h) for a, h in ((0, None), (1, "h1"), (2, "h1"))] == ["joined"] * 3
    assert w.ids == [0, 1, 2]
    # one publisher per agent with its own process, one per host
    assert [k for what, k in log if what == "declare"] == ["fleet/r1/agent/0/sense", "fleet/r1/host/h1/sense"]


def test_a_join_a_full_solid_world_has_no_room_for_is_refused_and_counted():
    # contact block: no spot where a cart overlaps nothing is no join (the loop goes on)
    r, log = roster()
    w = World(WorldConfig(n_obstacles=0, width=60, height=60, contact="block"), agent_ids=[])
    got = []
    for aid in range(40):
        assert r.token(aid, None, True)
        got.append(r.apply(w, aid, True, None))
    placed = len(w.ids)
    assert 0 < placed < 40 and got == ["joined"] * placed + [None] * (40 - placed)
    assert r.rejected == 40 - placed and not r.routed(39)


def test_a_host_s_scans_go_out_as_one_message():
    r, log = roster()
    w = World(WorldConfig(n_obstacles=20, seed=2), agent_ids=[])
    for aid, host in ((0, None), (1, "h1"), (2, "h1"), (3, None)):
        r.token(aid, host, True)
        r.apply(w, aid, True, host)
    s = w.sense()
    msgs = list(r.scan_messages(s, epoch=7))
    assert [p.key for p, _ in msgs] == [
        "fleet/r1/agent/0/sense",
        "fleet/r1/agent/3/sense",
        "fleet/r1/host/h1/sense",
    ]
    single = decode("sense", msgs[0][1])
    assert single["b"] == s.bearings[0] and single["e"] == 7
    h = decode("hsense", msgs[2][1])
    assert h["ids"] == [1, 2] and h["n"] == [len(s.distances[1]), len(s.distances[2])]
    assert f64_list(h["d"]).tolist() == s.distances[1] + s.distances[2]


def test_non_contiguous_host_members_are_cut_from_the_flat_scan():
    r, _ = roster()
    w = World(WorldConfig(n_obstacles=30, seed=3), agent_ids=[])
    for aid, host in ((0, "h"), (1, None), (2, "h")):
        r.token(aid, host, True)
        r.apply(w, aid, True, host)
    s = w.sense()
    h = decode("hsense", list(r.scan_messages(s, 0))[-1][1])
    assert h["ids"] == [0, 2] and f64_list(h["b"]).tolist() == s.bearings[0] + s.bearings[2]


def test_a_stranger_s_host_token_neither_takes_an_agent_over_nor_takes_it_out():
    # issue 13, item 5: alive/agent/0/host/evil for 2 s, then dropped, removed the real agent 0
    r, log = roster()
    w = World(WorldConfig(n_obstacles=0, border=False), agent_ids=[])
    for change in r.token(0, None, True):
        r.apply(w, *change)
    assert r.token(0, "evil", True) == [] and r.carrier_of(0) is None and r.rejected == 1
    assert r.token(0, "evil", False) == []
    assert r.alive_now() == {0} and 0 in w


def test_a_learner_that_moved_to_a_host_takes_over_when_its_old_token_goes():
    r, log = roster()
    w = World(WorldConfig(n_obstacles=0, border=False), agent_ids=[])
    for change in r.token(5, None, True):
        r.apply(w, *change)
    assert r.token(5, "h5", True) == []  # its new carrier, before the old token went: standby
    changes = r.token(5, None, False)
    assert changes == [(5, False, None), (5, True, "h5")]
    assert [r.apply(w, *c) for c in changes] == ["left", "joined"] and r.carrier_of(5) == "h5"
    assert ("undeclare", "fleet/r1/agent/5/sense") in log and ("declare", "fleet/r1/host/h5/sense") in log


def test_tokens_of_agents_the_world_does_not_admit_are_refused():
    log = []
    r = Roster(Keys("r1"), lambda key: Pub(key, log), admit=lambda aid: aid < 3)
    assert r.token(2, None, True) and r.token(7, None, True) == [] and r.token(400, "h", True) == []
    assert r.alive_now() == {2} and r.rejected == 2


def test_commands_change_the_world_or_say_why_not():
    w = World(WorldConfig(n_agents=1, seed=1))
    reply, effect = apply_command(w, {"cmd": "add_obstacle", "x": 10.0, "y": 20.0})
    assert reply["ok"] and effect is None and reply["result"]["id"] in w.obs_id
    reply, _ = apply_command(w, {"cmd": "add_obstacle", "x": 1e9, "y": 0.0})
    assert reply == {"ok": False, "error": reply["error"]} and "outside" in reply["error"]
    assert apply_command(w, {"cmd": "resize"})[0]["error"] == "resize needs w and h"
    assert apply_command(w, {"cmd": "pause"}) == ({"ok": True}, "pause")
    assert apply_command(w, {"cmd": "stop"})[1] == "stop"


def test_a_checkpoint_restores_the_world_and_the_counters():
    w = World(WorldConfig(n_agents=3, n_obstacles=10, seed=4))
    for _ in range(5):
        s = w.sense()
        w.step({a: 1 for a in s.ids})
    g = TickGate(member=lambda a: True)
    g.deadline_misses, g.stale = 7, 2
    data = checkpoint.pack(checkpoint.take("r1", w, g))
    g2 = TickGate(member=lambda a: True)
    w2 = checkpoint.restore(data, "r1", w.config, g2)
    assert w2.digest_bytes() == w.digest_bytes() and (g2.deadline_misses, g2.stale) == (7, 2)
    with pytest.raises(ConfigError, match="run r2"):
        checkpoint.restore(data, "r2", w.config, g2)
    with pytest.raises(ConfigError, match="not a world checkpoint"):
        checkpoint.restore(b"\xc1garbage", "r1", w.config, g2)
    st = msgpack.unpackb(data, raw=False)
    st["world"]["pos"] = {"dtype": "<f8", "shape": [1, 2], "data": np.zeros(2).tobytes()}  # arrays disagree
    with pytest.raises(ConfigError, match="do not agree"):
        checkpoint.restore(msgpack.packb(st, use_bin_type=True), "r1", w.config, g2)


def test_the_second_sensor_s_counts_go_with_each_scan():
    r, _ = roster()
    w = World(WorldConfig(width=300, height=250, n_obstacles=40, seed=4, second_sensor=True), agent_ids=[])
    for aid, host in ((0, None), (1, "h1"), (2, "h1"), (3, None)):
        r.token(aid, host, True)
        r.apply(w, aid, True, host)
    s = w.sense()
    no = s.n_obstacles.tolist()
    plain = list(r.scan_messages(s, 0))
    assert "o" not in decode("sense", plain[0][1]) and "o" not in decode("hsense", plain[-1][1])
    msgs = list(r.scan_messages(s, 0, second_sensor=True))
    assert [decode("sense", m)["o"] for _, m in msgs[:2]] == [no[0], no[3]]
    assert decode("hsense", msgs[2][1])["o"] == [no[1], no[2]]
    # a scan's first n_obstacles entries are obstacles, the rest the other agents
    for k in range(4):
        others = [j for j in range(4) if j != k]
        dists = [math.dist(w.pos[k], w.pos[j]) for j in others]
        agents_seen = sorted(d for d in dists if d < w.config.sensor_range)
        assert sorted(s.distances[k][no[k] :]) == pytest.approx(agents_seen)
    assert any(len(s.distances[k]) > no[k] for k in range(4))  # (some scan holds an agent)


def test_a_forged_obstacle_count_is_refused():
    from fleet.wire.errors import ProtocolError
    from fleet.wire.messages import encode, f64_bytes

    with pytest.raises(ProtocolError):
        decode("sense", encode("sense", t=1, b=[1.0], d=[2.0], o=2))  # more obstacles than entries
    with pytest.raises(ProtocolError):
        decode(
            "hsense",
            encode("hsense", t=1, ids=[0], n=[1], b=f64_bytes([1.0]), d=f64_bytes([2.0]), f=[0], o=[2]),
        )
    with pytest.raises(ProtocolError):
        decode(
            "hsense",
            encode("hsense", t=1, ids=[0], n=[1], b=f64_bytes([1.0]), d=f64_bytes([2.0]), f=[0], o=[]),
        )


def test_scan_messages_group_each_host_s_deciders_in_the_sensing_order():
    # hosts interleaved with one another and with agents of their own process, some respawned:
    # each host's message holds its deciders in the sensing order, hosts in the order of their
    # first decider, after the own-process agents' sense messages
    r, _ = roster()
    w = World(WorldConfig(n_obstacles=60, seed=5), agent_ids=[])
    rng = np.random.default_rng(3)
    carriers = [None, "b", "a", "c"]
    placed = {aid: carriers[int(rng.integers(4))] for aid in range(40)}
    for aid, host in placed.items():
        r.token(aid, host, True)
        r.apply(w, aid, True, host)
    s = w.sense()
    s.respawned = [bool(x) for x in rng.integers(0, 2, len(s.ids))]
    msgs = list(r.scan_messages(s, 9))
    own = [k for k, aid in enumerate(s.ids) if placed[aid] is None]
    hosts = list(dict.fromkeys(placed[aid] for aid in s.ids if placed[aid] is not None))
    assert [p.key for p, _ in msgs] == [f"fleet/r1/agent/{s.ids[k]}/sense" for k in own] + [
        f"fleet/r1/host/{h}/sense" for h in hosts
    ]
    for k, (_, data) in zip(own, msgs):
        m = decode("sense", data)
        assert (m["b"], m["d"], m["f"], m["e"]) == (s.bearings[k], s.distances[k], int(s.respawned[k]), 9)
    for h, (_, data) in zip(hosts, msgs[len(own) :]):
        rows = [k for k, aid in enumerate(s.ids) if placed[aid] == h]
        m = decode("hsense", data)
        assert m["ids"] == [s.ids[k] for k in rows] and m["n"] == [len(s.bearings[k]) for k in rows]
        assert m["f"] == [int(s.respawned[k]) for k in rows] and m["e"] == 9
        assert f64_list(m["b"]).tolist() == [x for k in rows for x in s.bearings[k]]
        assert f64_list(m["d"]).tolist() == [x for k in rows for x in s.distances[k]]
