"""The mediator process (`fleet mediator`, started by `fleet run --mediator`): one Zenoh client
with the overview. Wiring only: the logic is ``mediator/jams.py``.

It subscribes to the world's snapshots (what any viewer sees; a ring of one, so a slow
mediator reads the latest and drops the rest) and publishes ``advice`` on
``mediator/advice`` when it sees a jam. Agents that hear nothing behave as before, so it may
die and come back: the fleet goes on without it. It ends at the world's ``done``.

In a scenario with ``--allocation mediator`` it also assigns the bags: every ``board`` the world
posts on ``world/board`` (in order: each one is a tick's award) gets an ``assign`` on
``mediator/assign`` by the rule of ``fleet.wire.bids.assign``.
"""

from __future__ import annotations

import sys
import threading

import zenoh

from fleet.mediator.jams import Mediator
from fleet.mediator.options import OPTIONS, check
from fleet.options import parser
from fleet.runtime import stop_on_signals, watch_parent
from fleet.wire.bids import assign
from fleet.wire.errors import ConfigError, FleetError, ProtocolError
from fleet.wire.keys import Keys
from fleet.wire.messages import decode, encode
from fleet.wire.transport import make_config, open_session

__all__ = [
    "MediatorNode",
    "main",
    "say",
]


def say(msg: str) -> None:
    sys.stderr.write(f"fleet.mediator {msg}\n")
    sys.stderr.flush()


class MediatorNode:
    def __init__(
        self, session: zenoh.Session, run: str, stop: threading.Event, mediator: Mediator, advise: bool = True
    ) -> None:
        self.s, self.keys, self.stop, self.mediator, self.advise = session, Keys(run), stop, mediator, advise
        self.rejected = 0
        self.assigned = 0  # boards answered

    def on_done(self, sample: zenoh.Sample) -> None:
        try:
            decode("done", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        self.stop.set()

    def run(self) -> None:
        k, s = self.keys, self.s
        pub = s.declare_publisher(k.advice, congestion_control=zenoh.CongestionControl.DROP)
        assign_pub = s.declare_publisher(k.assign, congestion_control=zenoh.CongestionControl.BLOCK)
        snaps = s.declare_subscriber(k.snapshot, zenoh.handlers.RingChannel(1))
        boards = s.declare_subscriber(
            k.board, zenoh.handlers.FifoChannel(4096)
        )  # (each board is a tick's award)
        decl = [
            snaps,
            boards,
            assign_pub,
            s.declare_subscriber(k.done, self.on_done),
            s.liveliness().declare_token(k.alive_mediator),
        ]
        say(f"run {k.run}: watching the world's snapshots and boards")
        try:
            while not self.stop.is_set():
                if self.answer_boards(boards, assign_pub):
                    continue
                sample = snaps.try_recv() if self.advise else None  # (the latest snapshot: a ring of one)
                if sample is None:
                    self.stop.wait(0.001 if self.assigned else 0.005)  # (boards: the world waits on each)
                    continue
                try:
                    snap = decode("snapshot", sample.payload.to_bytes())
                    a = snap["agents"]
                    advice = self.mediator.see(snap["tick"], a["id"], a["xy"], a["heading"], a["waiting"])
                except (ProtocolError, KeyError, TypeError, ValueError, IndexError):
                    self.rejected += 1  # a forged or malformed snapshot: dropped, counted
                    continue
                if advice is not None:
                    steer = (
                        {"to": [a for a, _ in advice.steer], "deg": [d for _, d in advice.steer]}
                        if advice.steer
                        else {}
                    )
                    pub.put(
                        encode(
                            "advice", t=advice.t, go=advice.go, wait=advice.wait, until=advice.until, **steer
                        )
                    )
        finally:
            for d in decl:
                d.undeclare()
            pub.undeclare()
            m = self.mediator
            say(
                f"advised {m.advised} times, told {m.told_to_wait} agents to wait, steered {m.steered}; "
                f"assigned bags on {self.assigned} boards; {self.rejected} messages rejected"
            )

    def answer_boards(self, boards, pub) -> bool:
        """Answer every board waiting (the world waits for each in lockstep); True if there was one."""
        got = False
        while (sample := boards.try_recv()) is not None:
            got = True
            try:
                b = decode("board", sample.payload.to_bytes())
            except ProtocolError:
                self.rejected += 1  # a forged or malformed board: dropped, counted
                continue
            pub.put(encode("assign", t=b["t"], to=[list(p) for p in assign(b["bags"], b["carts"])]))
            self.assigned += 1
        return got


def main(argv: list[str] | None = None) -> int:
    """`python -m fleet.mediator.node --run R --connect ...` (mediator/options.py)."""

    try:
        a = parser("fleet mediator", "Watch a fleet from above and advise its jams.", OPTIONS).parse_args(
            argv
        )
    except SystemExit as e:
        return 2 if e.code else 0
    stop = stop_on_signals()
    watch_parent(stop)
    try:
        check(a.radius, a.min_size, a.stuck_px, a.hold)
        Keys(a.run)
        if not a.connect and a.zenoh_config is None:
            raise ConfigError("give --connect ENDPOINT (or --zenoh-config FILE)")
        conf = make_config(
            "client", connect=a.connect, config_file=a.zenoh_config, connect_timeout=a.connect_timeout
        )
        with open_session(conf) as session:
            MediatorNode(
                session, a.run, stop, Mediator(a.radius, a.min_size, a.stuck_px, a.hold, a.steer), a.advise
            ).run()
    except FleetError as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
