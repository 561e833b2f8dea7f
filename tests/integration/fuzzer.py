"""A hostile client for the fuzz test: publishes garbage on every key a fleet's processes
subscribe to, and queries every queryable with garbage, from its own OS process.

`python -m tests.integration.fuzzer --connect EP --run R --agents 0,1,2,3 [--hosts h0,h2]`
prints one JSON line: how many messages it sent, per key kind.
"""

import argparse
import json
import math
import random
import time

import msgpack

from fleet.wire.keys import Keys
from fleet.wire.messages import SCHEMA_VERSION, encode, f64_bytes
from fleet.wire.transport import make_config, open_session

FAR = 2**40  # a tick absurdly far in the future


def payloads(kind: str, rng: random.Random) -> list[bytes]:
    """Every kind of bad message for ``kind``: none of them may be taken as valid."""
    good = {
        "sense": dict(t=FAR, b=[1.0], d=[50.0], f=0),
        "hsense": dict(t=FAR, ids=[0], n=[1], b=f64_bytes([1.0]), d=f64_bytes([50.0]), f=[0]),
        "act": dict(t=FAR, a=1, r=1.0, s=3),
        "hact": dict(t=FAR, ids=[0], a=[1], r=[1.0], s=[3]),
        "report": dict(steps=10, q="ab" * 32, coverage=3, rss=28.0, final=False, rej=0, t=FAR),
        "hreport": dict(
            ids=[0], steps=[10], q=b"\xab" * 32, coverage=[3], t=[FAR], rss=28.0, final=False, rej=0
        ),
        "events": dict(
            t=FAR,
            dec=[0],
            col=[0],
            ent=[0],
            left=[],
            mv=[0],
            step=1.0,
            rw=[1.0],
            late=0,
            miss=0,
            rej=0,
            obs=1,
            alive=1,
        ),
        "done": dict(
            t=1, digest="00", obs=1, border=1, late=0, rej=0, wall=1.0, rss=1.0, reason="duration", miss=0
        ),
        "snapshot": dict(tick=FAR, size=[10.0, 10.0], obstacles={}, agents={"id": [1]}),
        "qtable": dict(approach="cardinal", states=16, q=[0.0] * 64, visits=[0] * 16),
        "command": dict(cmd="resize", w=float("nan"), h=1.0),
    }[kind]
    out = [
        bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64))),  # random bytes
        encode(kind, **good)[: max(1, len(encode(kind, **good)) // 2)],  # truncated msgpack
        msgpack.packb({**good, "v": SCHEMA_VERSION + 1, "k": kind}),  # wrong schema version
        msgpack.packb({"v": SCHEMA_VERSION, "k": kind}),  # missing fields
        msgpack.packb(
            {**good, "v": SCHEMA_VERSION, "k": kind, "extra": [1, 2, 3]}
        ),  # extra fields, future tick
        msgpack.packb([1, 2, 3]),  # not a map
        b"",
    ]
    for name in list(good)[:3]:  # wrong types
        out.append(msgpack.packb({**good, name: "x", "v": SCHEMA_VERSION, "k": kind}))
    numbers = {
        k: v
        for k, v in good.items()
        if isinstance(v, float) or (isinstance(v, list) and v and isinstance(v[0], float))
    }
    for name, v in numbers.items():  # NaN and infinities
        for bad in (math.nan, math.inf, -math.inf):
            out.append(
                msgpack.packb(
                    {
                        **good,
                        name: [bad] * len(v) if isinstance(v, list) else bad,
                        "v": SCHEMA_VERSION,
                        "k": kind,
                    }
                )
            )
    if kind == "sense":  # huge arrays
        big = [1.0] * 200_000
        out.append(msgpack.packb({**good, "b": big, "d": big, "t": 5, "v": SCHEMA_VERSION, "k": kind}))
    if kind == "hsense":
        big = f64_bytes([1.0]) * 4_000_001
        out.append(
            msgpack.packb(
                {**good, "n": [4_000_001], "b": big, "d": big, "t": 5, "v": SCHEMA_VERSION, "k": kind}
            )
        )
        nan = f64_bytes([float("nan")])
        out.append(msgpack.packb({**good, "b": nan, "d": nan, "v": SCHEMA_VERSION, "k": kind}))
    if "t" in good:  # stale ticks
        out.append(encode(kind, **{**good, "t": 0}))
    return out


def forge(s, k: Keys, agents: list[int], hosts: list[str], sent: dict) -> None:
    """Well-formed forgeries (issue 13, items 3 to 6), timed on the real run: its epoch and tick
    are read off the world's own events first."""
    import zenoh

    seen: list[dict] = []
    sub = s.declare_subscriber(k.events, lambda smp: seen.append(msgpack.unpackb(smp.payload.to_bytes())))
    t_end = time.monotonic() + 10
    while not seen and time.monotonic() < t_end:
        time.sleep(0.05)
    sub.undeclare()
    if not seen:
        return
    e, t = seen[-1]["e"], seen[-1]["t"]
    import os

    parts = set((os.environ.get("FORGE_PARTS") or "events,sense,qtable,snapshot,token").split(","))

    def put(key, data, kind):
        if kind.split()[-1] not in parts and kind.split()[-1].rstrip("s") not in parts:
            return
        s.put(key, data)
        sent[kind] = sent.get(kind, 0) + 1

    ev = dict(
        dec=[0], col=[0], ent=[0], left=[], mv=[0], step=1.0, rw=[1.0], late=0, miss=0, rej=0, obs=1, alive=1
    )
    put(k.events, encode("events", t=t + 4_000_000, e=e + 1, **ev), "forged events")  # a new epoch far ahead
    put(k.events, encode("events", t=t + 4_000_001, e=e + 1, **ev), "forged events")  # and its confirmation
    put(k.events, encode("events", t=t + 2, e=e, **{**ev, "step": 1e308}), "forged events")
    many = list(range(10_000_000, 10_500_000))
    for j in range(4):
        put(
            k.events,
            encode("events", t=t + 3 + j, e=e, **{**ev, "dec": many, "mv": many, "rw": [None] * len(many)}),
            "forged events",
        )
    for aid in agents:  # the real epoch, far ahead
        put(k.sense(aid), encode("sense", t=t + 4_000_000, b=[1.0], d=[50.0], f=0, e=e), "forged sense")
    for h in hosts:
        put(
            k.host_sense(h),
            encode(
                "hsense",
                t=t + 4_000_000,
                ids=[agents[0]],
                n=[1],
                b=f64_bytes([1.0]),
                d=f64_bytes([50.0]),
                f=[0],
                e=e,
            ),
            "forged hsense",
        )
    big = [1.0] * 99_999
    for j in range(100):  # Q-tables kept forever
        put(
            k.qtable(agents[j % len(agents)] if j % 2 else 50_000 + j),
            encode("qtable", approach="cardinal", states=16, q=[0.0] * 64, visits=[0] * 16)
            if j % 2
            else encode(
                "qtable", approach="angle-distance", states=24_999, q=big + [0.0] * 1, visits=[0] * 24_999
            ),
            "forged qtable",
        )
    hostile = 'red"><img src=x onerror="window.__pwned=1">'
    put(
        k.snapshot,
        encode(
            "snapshot",
            tick=t + 5,
            size=[100.0, 100.0],
            obstacles={},
            agents={
                "id": [0],
                "xy": [[1.0, 1.0]],
                "colour": [hostile],
                "heading": [0.0],
                "waiting": [False],
                "colliding": [False],
            },
        ),
        "forged snapshot",
    )
    if "token" not in parts:
        return
    hijack = s.liveliness().declare_token(
        f"{k.prefix}/alive/agent/{agents[0]}/host/evil"
    )  # a carrier's token
    phantoms = [s.liveliness().declare_token(f"{k.prefix}/alive/agent/{90_000 + j}") for j in range(300)]
    sent["forged token"] = 1 + len(phantoms)
    time.sleep(2.0)
    hijack.undeclare()
    for tok in phantoms:
        tok.undeclare()
    time.sleep(0.5)
    del zenoh


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--run", required=True)
    p.add_argument("--agents", default="0")
    p.add_argument("--hosts", default="")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--forge", action="store_true", help="also the well-formed forgeries of issue 13 (items 3-6)"
    )
    a = p.parse_args()
    rng = random.Random(a.seed)
    k = Keys(a.run)
    agents = [int(x) for x in a.agents.split(",") if x]
    hosts = [h for h in a.hosts.split(",") if h]
    targets: list[tuple[str, str]] = []
    for aid in agents:
        targets += [
            (k.sense(aid), "sense"),
            (k.act(aid), "act"),
            (k.report(aid), "report"),
            (k.qtable(aid), "qtable"),
        ]
    unknown = 999_999
    targets += [
        (k.act(unknown), "act"),
        (k.report(unknown), "report"),
        (k.sense(unknown), "sense"),
        (f"{k.prefix}/agent/not-a-number/act", "act"),
    ]
    for h in hosts:
        targets += [(k.host_sense(h), "hsense"), (k.host_act(h), "hact"), (k.host_report(h), "hreport")]
    targets += [
        (k.host_act("nobody"), "hact"),
        (k.host_report("nobody"), "hreport"),
        (k.events, "events"),
        (k.done, "done"),
        (k.snapshot, "snapshot"),
    ]
    sent: dict[str, int] = {}
    conf = make_config("client", connect=[a.connect])
    with open_session(conf) as s:
        # hact for real agents from the wrong host: refused, not taken
        if hosts:
            s.put(
                k.host_act("intruder"),
                encode("hact", t=1, ids=agents, a=[1] * len(agents), r=[0.0] * len(agents)),
            )
        for key, kind in targets:
            for data in payloads(kind, rng):
                s.put(key, data)
                sent[kind] = sent.get(kind, 0) + 1
            time.sleep(0.01)
        for key in (k.command, k.config, k.status):  # queryables
            for data in payloads("command", rng):
                for reply in s.get(key, payload=data, timeout=2.0):
                    pass
                sent["query"] = sent.get("query", 0) + 1
        # liveliness tokens with malformed agent ids
        tokens = [
            s.liveliness().declare_token(f"{k.prefix}/alive/agent/{bad}")
            for bad in ("x", "-1", "99999999999")
        ]
        time.sleep(0.5)
        for t in tokens:
            t.undeclare()
        sent["token"] = len(tokens)
        time.sleep(0.5)
        if a.forge:
            forge(s, k, agents, hosts, sent)
    print(json.dumps(sent))


if __name__ == "__main__":
    main()
