"""The protocol module: every message kind round-trips; every malformed message is refused."""

import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleet.wire.errors import ConfigError, ProtocolError
from fleet.wire.keys import Keys, check_run_id
from fleet.wire.messages import SCHEMA_VERSION, decode, encode, f64_bytes

GOOD = {
    "sense": dict(t=3, b=[1.5, 350.0], d=[12.0, 99.0], f=1),
    "act": dict(t=3, a=2, r=-10.0, s=44),
    "events": dict(
        t=3,
        dec=[0, 1],
        col=[1],
        ent=[1],
        left=[],
        mv=[0, 1],
        step=1.0,
        rw=[5.0, None],
        late=0,
        miss=0,
        rej=0,
        obs=250,
        alive=2,
    ),
    "done": dict(
        t=100,
        digest="ab" * 32,
        obs=250,
        border=194,
        late=0,
        rej=0,
        wall=1.5,
        rss=50.0,
        reason="duration",
        miss=0,
    ),
    "report": dict(steps=10, q="cd" * 32, coverage=3, rss=28.0, final=True, rej=0, t=99),
    "snapshot": dict(tick=1, size=[100.0, 50.0], obstacles={"id": []}, agents={"id": []}),
    "config": dict(
        world={"seed": 1}, learner={"approach": "cardinal"}, clock="lockstep", run="r1", duration=None
    ),
    "command": dict(cmd="add_obstacle", x=10.0, y=20.0),
    "reply": dict(ok=False, error="no"),
    "status": dict(run="r1", tick=5),
    "hsense": dict(
        t=3,
        ids=[4, 5],
        n=[1, 0],
        b=f64_bytes([1.5]),
        d=f64_bytes([12.0]),
        f=[0, 1],
        g=[[10.0, 40.0], [350.5, 0.0]],
        p=[[1.0, 2.0, 0.5], [3.0, 4.0, 0.0]],
        job=[0, 2],
    ),
    "hact": dict(t=3, ids=[4, 5], a=[0, 3], r=[5.0, -1.0], s=[2, 9], bid=[[5, 1, 17, 250.0]]),
    "board": dict(t=7, bags=[[3, 50.0, 60.5]], carts=[[1, 10.0, 20.0], [4, 0.0, 0.0]]),
    "assign": dict(t=7, to=[[3, 1]]),
    "hreport": dict(
        ids=[4, 5],
        steps=[10, 0],
        q=b"\x01" * 64,
        coverage=[3, 0],
        t=[99, 0],
        rss=61.0,
        final=False,
        rej=0,
        lost=[5],
    ),
}


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_round_trip(kind):
    m = decode(kind, encode(kind, **GOOD[kind]))
    assert m["v"] == SCHEMA_VERSION and m["k"] == kind
    for key, value in GOOD[kind].items():
        assert m[key] == value


def _raw(**m):
    return msgpack.packb(m)


BAD = [
    ("sense", b"\x00\xff\x13garbage", "not msgpack"),
    ("sense", msgpack.packb([1, 2, 3]), "not a map"),
    ("sense", _raw(v=99, k="sense", t=1, b=[], d=[]), "schema version"),
    ("sense", _raw(v=1, k="act", t=1, b=[], d=[]), "kind"),
    ("sense", _raw(v=1, k="sense", b=[], d=[]), "missing field 't'"),
    ("sense", _raw(v=1, k="sense", t=-1, b=[], d=[]), "bad field 't'"),
    ("sense", _raw(v=1, k="sense", t="1", b=[], d=[]), "bad field 't'"),
    ("sense", _raw(v=1, k="sense", t=1, b=[float("nan")], d=[1.0]), "bad field 'b'"),
    ("sense", _raw(v=1, k="sense", t=1, b=[1.0], d=[float("inf")]), "bad field 'd'"),
    ("sense", _raw(v=1, k="sense", t=1, b=[1.0, 2.0], d=[1.0]), "differ in length"),
    ("sense", _raw(v=1, k="sense", t=1, b=[0.0] * 100_001, d=[0.0] * 100_001), "too long"),
    ("act", _raw(v=1, k="act", t=1, a=7), "bad field 'a'"),
    ("act", _raw(v=1, k="act", t=1, a=True), "bad field 'a'"),
    ("act", _raw(v=1, k="act", t=1, a=1, r=float("nan")), "bad field 'r'"),
    (
        "events",
        _raw(
            v=1,
            k="events",
            t=1,
            dec=[-3],
            col=[],
            ent=[],
            left=[],
            mv=[],
            step=1.0,
            rw=[],
            late=0,
            miss=0,
            rej=0,
            obs=0,
            alive=0,
        ),
        "bad field 'dec'",
    ),
    ("command", _raw(v=1, k="command", cmd="format_disk"), "unknown command"),
    ("hsense", _raw(v=1, k="hsense", t=1, ids=[1, 2], n=[0], b=b"", d=b"", f=[0]), "do not agree"),
    ("hsense", _raw(v=1, k="hsense", t=1, ids=[1], n=[1], b=f64_bytes([1.0]), d=b"", f=[0]), "do not agree"),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[2], b=f64_bytes([1.0]), d=f64_bytes([1.0]), f=[0]),
        "do not agree",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[1], b=f64_bytes([float("nan")]), d=f64_bytes([1.0]), f=[0]),
        "bad field 'b'",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[1], b=f64_bytes([1.0]), d=f64_bytes([float("inf")]), f=[0]),
        "bad field 'd'",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[1], b=[1.0], d=f64_bytes([1.0]), f=[0]),
        "bad field 'b'",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[1], b=b"1234567", d=f64_bytes([1.0]), f=[0]),
        "bad field 'b'",
    ),
    ("hsense", _raw(v=1, k="hsense", t=1, ids=[1], n=[-1], b=b"", d=b"", f=[0]), "bad field 'n'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1, 2], a=[0], r=[1.0]), "differ in length"),
    # a host's carts: goals, poses and tasks pair with its ids; an answer is for a cart it acts for
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1, 2], n=[0, 0], b=b"", d=b"", f=[0, 0], g=[[10.0, 5.0]]),
        "do not pair",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[0], b=b"", d=b"", f=[0], p=[[1.0, 2.0, 0.0], [1.0, 2.0, 0.0]]),
        "do not pair",
    ),
    (
        "hsense",
        _raw(v=1, k="hsense", t=1, ids=[1], n=[0], b=b"", d=b"", f=[0], g=[[360.0, 5.0]]),
        "bad field 'g'",
    ),
    ("hsense", _raw(v=1, k="hsense", t=1, ids=[1], n=[0], b=b"", d=b"", f=[0], job=[3]), "bad field 'job'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1], a=[0], r=[1.0], bid=[[2, 0, 7, 4.0]]), "did not act for"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1], a=[0], r=[1.0], bid=[[1, 0, 7, -4.0]]), "bad field 'bid'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1], a=[0], r=[1.0], bid=[[1, 0, 7]]), "bad field 'bid'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1], a=[9], r=[1.0]), "bad field 'a'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[-1], a=[0], r=[1.0]), "bad field 'ids'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1], a=[True], r=[1.0]), "bad field 'a'"),
    ("hact", _raw(v=1, k="hact", t=1, ids=[1.0], a=[0], r=[1.0]), "bad field 'ids'"),
    (
        "hreport",
        _raw(
            v=1,
            k="hreport",
            ids=[1, 2],
            steps=[1, 1],
            q=b"\x00" * 32,
            coverage=[0, 0],
            t=[0, 0],
            rss=1.0,
            final=False,
            rej=0,
        ),
        "differ in length",
    ),
    (
        "hreport",
        _raw(
            v=1,
            k="hreport",
            ids=[1],
            steps=[1],
            q="ab" * 32,
            coverage=[0],
            t=[0],
            rss=1.0,
            final=False,
            rej=0,
        ),
        "bad field 'q'",
    ),
    (
        "hreport",
        _raw(
            v=1,
            k="hreport",
            ids=[1],
            steps=[-1],
            q=b"\x00" * 32,
            coverage=[0],
            t=[0],
            rss=1.0,
            final=False,
            rej=0,
        ),
        "bad field 'steps'",
    ),
    ("sense", _raw(v=1, k="sense", t=1, b=[True], d=[1.0]), "bad field 'b'"),
    ("sense", _raw(v=1, k="sense", t=1, b=["1"], d=[1.0]), "bad field 'b'"),
    ("sense", _raw(v=1, k="sense", t=1, b=[1e308, 1e308], d=[1.0, 1.0]), "bad field 'b'"),
    (
        "events",
        _raw(
            v=1,
            k="events",
            t=1,
            dec=[],
            col=[],
            ent=[],
            left=[],
            mv=[],
            step=1.0,
            rw=[None, float("-inf")],
            late=0,
            miss=0,
            rej=0,
            obs=0,
            alive=0,
        ),
        "bad field 'rw'",
    ),
    ("command", _raw(v=1, k="command", cmd="add_obstacle", x="here"), "bad field 'x'"),
    # the mediator's board and its answer: [id, x, y] finite, [bag, cart] of two ids
    ("board", _raw(v=1, k="board", t=1, bags=[[3, 50.0]], carts=[]), "bad field 'bags'"),
    ("board", _raw(v=1, k="board", t=1, bags=[], carts=[[1, float("nan"), 0.0]]), "bad field 'carts'"),
    ("board", _raw(v=1, k="board", t=1, bags=[[-3, 1.0, 1.0]], carts=[]), "bad field 'bags'"),
    (
        "board",
        _raw(v=1, k="board", t=1, bags=[[3, 1.0, 1.0], [4, 1.0, 1.0]], carts=[[1, 0.0, 0.0]]),
        "more bags than idle carts",
    ),
    ("assign", _raw(v=1, k="assign", t=1, to=[[3, 1, 2]]), "bad field 'to'"),
    ("assign", _raw(v=1, k="assign", t=1, to=[[3]]), "bad field 'to'"),
    ("assign", _raw(v=1, k="assign", t=1, to=[[3, -1]]), "bad field 'to'"),
]


@pytest.mark.parametrize("kind,data,msg", BAD, ids=[f"{k}-{m}" for k, _, m in BAD])
def test_malformed_messages_are_refused(kind, data, msg):
    with pytest.raises(ProtocolError, match=msg):
        decode(kind, data)


@given(st.binary(max_size=200))
def test_random_bytes_never_crash_the_decoder(data):
    for kind in GOOD:
        try:
            decode(kind, data)
        except ProtocolError:
            pass


def test_extra_fields_are_ignored():
    m = decode("act", encode("act", t=1, a=0, extra=[1, 2, 3]))
    assert m["a"] == 0


def test_keys_live_under_the_run_prefix():
    k = Keys("run-7")
    for key in (
        k.config,
        k.command,
        k.events,
        k.snapshot,
        k.done,
        k.status,
        k.sense(3),
        k.act(3),
        k.report(3),
        k.alive_agent(3),
        k.alive_world,
        k.alive_monitor,
    ):
        assert key.startswith("fleet/run-7/")
    assert k.agent_id_of(k.act(42)) == 42 and k.agent_id_of(k.alive_agent(5)) == 5
    for bad in (
        "fleet/run-7/agent/x/act",
        "fleet/run-7/agent/-1/act",
        "fleet/run-7/world/events",
        "fleet/run-7/agent/99999999999/act",
    ):
        with pytest.raises(ProtocolError):
            k.agent_id_of(bad)


@pytest.mark.parametrize("run", ["", "a/b", "a*", "$x", "x" * 65, "é"])
def test_bad_run_ids(run):
    with pytest.raises(ConfigError):
        check_run_id(run)


def test_floats_survive_exactly():
    # lockstep equivalence of the two transports rests on exact float64 round trips
    xs = [math.pi, 1e-300, 359.99999999999994, 0.1 + 0.2]
    assert decode("sense", encode("sense", t=0, b=xs, d=xs))["b"] == xs


def test_host_keys():
    k = Keys("r")
    assert k.host_of(k.host_act("h0")) == "h0" and k.host_of(k.host_sense("gw-2")) == "gw-2"
    token = k.alive_agent(7, "h0")
    assert k.agent_id_of(token) == 7 and k.host_of(token) == "h0"
    assert k.host_of(k.alive_agent(7)) is None and k.host_of(k.act(7)) is None
    assert Keys("host").host_of("fleet/host/agent/3/act") is None  # a run called "host" is not a host key
    for bad in ("fleet/r/host/a*b/act", "fleet/r/host"):
        with pytest.raises(ProtocolError):
            k.host_of(bad)


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def follower(jump=12):
    from fleet.wire.ticks import TickFollower

    clock = Clock()
    return TickFollower(jump, now=clock), clock


def test_a_follower_takes_the_world_s_ticks_in_order():
    f, _ = follower()
    assert f.take(0, 7) and f.take(1, 7) and f.take(11, 7)  # a Wait of 10 ticks: a jump it expects
    assert not f.take(11, 7) and not f.take(5, 7)  # a repeat, an old tick
    assert f.last == 11


def test_one_forged_far_future_tick_cannot_carry_a_learner_away():
    # issue 13, item 4: a forged sense with the real epoch and tick t + 4,000,000
    f, _ = follower()
    for t in range(10):
        assert f.take(t, 7)
    assert not f.take(4_000_010, 7) and not f.take(4_000_011, 7)  # even a confirming pair: too far
    assert all(f.take(t, 7) for t in range(10, 20))  # the real ticks go on
    assert not f.take(5, 7)  # and a confirmed stream never goes back


def test_a_real_jump_is_taken_on_its_second_tick():
    f, clock = follower()
    f.take(100, 7)
    f.take(101, 7)
    clock.t += 4.0  # the link was cut for 4 s, the world went on
    assert not f.take(600, 7)  # the first tick after it waits...
    assert f.take(601, 7)  # ...for the next one, which confirms it
    f2, _ = follower()
    f2.take(4_000_000, 7)  # a forged first tick (before the real ones came)
    assert not f2.take(0, 7) and f2.take(1, 7)  # the real stream takes over on its second tick


def test_a_restarted_world_rewinds_and_is_taken_at_once():
    f, clock = follower()
    for t in range(600):
        f.take(t, 7)
    assert not f.take(500, 8) and not f.take(501, 8)  # another epoch while the world runs: a forgery
    f.world_gone()  # the world's token ended: the next epoch may be its restart
    assert f.take(500, 8)  # at its checkpoint: taken at once
    assert f.take(501, 8) and not f.take(602, 7)  # and the old epoch is over
    f.world_gone()
    assert not f.take(90_000, 9) and not f.take(90_001, 9)  # a new epoch far ahead: not so soon
    clock.t += 10.0  # cut off while the world restarted: a far new epoch, in time
    assert not f.take(90_000, 9) and f.take(90_001, 9)


def test_a_stale_tick_without_an_epoch_is_no_new_world():
    # the fuzz test's "stale tick" (t = 0, no epoch) once rewound a learner to tick 0, so that a
    # forged done for tick 1 ended its run
    f, _ = follower()
    for t in range(100):
        f.take(t, 7)
    assert not f.take(0, None) and f.take(100, 7)


@given(
    st.lists(
        st.tuples(
            st.integers(0, 3),
            st.integers(-2, 40),
            st.sampled_from([7, 8, None]),
            st.booleans(),
            st.floats(0.0, 5.0),
        ),
        max_size=60,
    )
)
def test_take_all_answers_as_each_follower_s_take(steps):
    # a learner host takes a tick for all its learners at once (fleet.wire.ticks.take_all): the
    # answers and the states of one take each, whatever the ticks, epochs and worlds gone
    from fleet.wire.ticks import TickFollower, take_all

    clock = Clock()
    one = [TickFollower(12, now=clock) for _ in range(4)]
    many = [TickFollower(12, now=clock) for _ in range(4)]
    for who, dt, epoch, gone, wait in steps:
        clock.t += wait
        if gone:
            one[who].world_gone()
            many[who].world_gone()
        t = max(0, (one[who].last if one[who].last >= 0 else 0) + dt)
        expect = [one[k].take(t, epoch) if k != who else False for k in range(4)]
        assert take_all([f if k != who else None for k, f in enumerate(many)], t, epoch) == expect
        for a, b in zip(one, many):
            assert [getattr(a, s) for s in TickFollower.__slots__ if s != "_now"] == [
                getattr(b, s) for s in TickFollower.__slots__ if s != "_now"
            ]


@given(st.lists(st.binary(min_size=8, max_size=8), max_size=12))
def test_a_flat_scan_is_finite_exactly_when_each_value_is(words):
    """all_finite_f64 reads the exponent bits: it agrees with math.isfinite on any bit pattern
    (infinities, NaNs with any payload, subnormals, the largest finite values)."""
    import struct

    from fleet.wire.messages import all_finite_f64

    data = b"".join(words)
    assert all_finite_f64(data) == all(map(math.isfinite, struct.unpack(f"<{len(words)}d", data)))
    for bad in (float("inf"), -float("inf"), float("nan")):
        assert not all_finite_f64(data + f64_bytes([bad]) + data)
    assert all_finite_f64(f64_bytes([1.7976931348623157e308, -1.7976931348623157e308, 5e-324]))


def test_flat_scans_survive_exactly():
    from fleet.wire.messages import f64_list

    xs = [math.pi, 1e-300, 359.99999999999994, 0.0, -0.0]
    m = decode("hsense", encode("hsense", t=0, ids=[1], n=[5], b=f64_bytes(xs), d=f64_bytes(xs), f=[0]))
    assert f64_list(m["b"]).tolist() == xs


def test_ends_this_run():
    from fleet.wire.ticks import MAX_TICK_JUMP, ends_this_run

    assert ends_this_run(100, 99) and ends_this_run(99, 99) and ends_this_run(0, -1)
    assert not ends_this_run(1, 99)  # the end of an earlier run
    assert not ends_this_run(99 + MAX_TICK_JUMP + 1, 99)  # absurdly far ahead


def _events(**extra) -> bytes:
    return encode("events", **{**GOOD["events"], **extra})


def test_the_events_jam_fields_are_optional_and_checked():
    # issue 47: blk (contacts), stk (stuck), dl (new deadlocks), dlk (deadlocked); absent: none
    plain = decode("events", _events())
    assert not {"blk", "stk", "dl", "dlk"} & set(plain)
    m = decode("events", _events(blk=[0, 1], stk=[1], dl=1, dlk=[0, 1]))
    assert (m["blk"], m["stk"], m["dl"], m["dlk"]) == ([0, 1], [1], 1, [0, 1])
    for bad, says in (
        (dict(blk=[-1]), "bad field 'blk'"),
        (dict(stk=[0, 1, 2]), "do not fit"),  # more stuck carts than agents
        (dict(blk=[0], dlk=[0, 1]), "do not fit"),  # a deadlocked cart was blocked
        (dict(blk=[0, 1], dlk=[0, 1], dl=3), "do not fit"),  # more deadlocks than carts in them
        (dict(dl=-1), "bad field 'dl'"),
        (dict(dl=True), "bad field 'dl'"),
    ):
        with pytest.raises(ProtocolError, match=says):
            decode("events", _events(**bad))


def test_the_jam_fields_are_there_only_when_not_empty():
    from fleet.wire.messages import jam_fields

    assert jam_fields([], [], 0, []) == {}
    assert jam_fields([3], [], 0, []) == {"blk": [3]}
    assert jam_fields([3, 4], [5], 1, [3, 4]) == {"blk": [3, 4], "stk": [5], "dl": 1, "dlk": [3, 4]}
