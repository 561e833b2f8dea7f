"""The world process: the authoritative World behind Zenoh (router mode). Wiring only.

The decisions live in pure objects with tests of their own: the tick gate (which actions a
tick takes, ``world/gate.py``), the roster (who is in, which key carries whose scans,
``world/roster.py``), the clock (``world/clock.py``), the tick cycle shared with the
in-process runner (``world/cycle.py``), commands (``world/commands.py``) and checkpoints
(``world/checkpoint.py``). This module opens the session, declares, hands every message to
those objects, and publishes what they return. Callbacks only decode and hand over; the tick
loop owns the World.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import queue
import signal
import subprocess
import sys
import threading
import time

import zenoh

from fleet.options import parser
from fleet.runtime import open_log, peak_rss_mb, quiet_gc, stop_on_signals, watch_parent
from fleet.wire.errors import FleetError, ProtocolError
from fleet.wire.keys import Keys
from fleet.wire.messages import DONE_LINGER_S, decode, encode
from fleet.wire.spec import RunSpec, spec_from_dict
from fleet.wire.transport import direct, listened, loopback_of, make_config, open_session
from fleet.world.checkpoint import Checkpointer
from fleet.world.clock import Clock
from fleet.world.commands import PAUSE, RESUME, STOP, apply_command
from fleet.world.cycle import run_ticks
from fleet.world.gate import TickGate
from fleet.world.options import OPTIONS, SPEC, admission
from fleet.world.outbox import (
    cmdlog_message,
    events_message,
    obstacle_count,
    snapshot_every,
    snapshot_message,
)
from fleet.world.roster import Roster
from fleet.world.sim import World

__all__ = [
    "BLOCK",
    "DROP",
    "STATE",
    "WorldNode",
    "main",
    "percentiles",
    "serve",
]

log = logging.getLogger("fleet.world")

STATE = "world-state.msgpack"
BLOCK, DROP = zenoh.CongestionControl.BLOCK, zenoh.CongestionControl.DROP


class WorldNode:
    """The world's side of the protocol. ``run()`` blocks until the run ends or ``stop``."""

    #: The tick cycle sends the next tick's scans before this tick's events, in lockstep too: the
    #: learners (other processes) compute while the world publishes (world/cycle.py).
    pipeline = True

    def __init__(
        self,
        spec: RunSpec,
        session: zenoh.Session,
        stop: threading.Event,
        join_timeout: float = 30.0,
        agent_timeout: float = 2.0,
        resume: bool = False,
        wait_monitor: bool = False,
        admit=None,
    ) -> None:
        self.spec, self.s, self.stop = spec, session, stop
        self.keys = Keys(spec.run)
        self.join_timeout, self.agent_timeout, self.wait_monitor = join_timeout, agent_timeout, wait_monitor
        self.monitor_up = threading.Event()
        self.world = World(spec.world, agent_ids=[])
        self.world.check_room(spec.world.n_agents)  # free spots cannot exist for them: refused (exit 2)
        self.gate = TickGate(member=lambda aid: aid in self.world)
        self.roster = Roster(
            self.keys,
            lambda key: session.declare_publisher(key, congestion_control=BLOCK),
            admit or (lambda aid, n=spec.world.n_agents: 0 <= aid < n),
        )
        # A new epoch per world process: after a restart, receivers take its ticks afresh.
        self.epoch = int.from_bytes(os.urandom(6), "little")
        self.membership: queue.SimpleQueue = queue.SimpleQueue()  # (aid, up, host) for the loop
        self.commands: queue.SimpleQueue = queue.SimpleQueue()  # (message, reply box, done)
        self.clock = Clock(spec.world.tick_rate, spec.clock == "realtime", agent_timeout)
        self.snap_every = snapshot_every(spec.world.tick_rate)
        self.frames = 0
        self.is_paused = False
        # per tick: ms from the first scan out to the last action in (or the deadline), and ms
        # publishing the scans; the last 100,000 ticks
        self.wait_ms: collections.deque = collections.deque(maxlen=100_000)
        self.pub_ms: collections.deque = collections.deque(maxlen=100_000)
        self.last_decision: dict[int, tuple[int, float | None]] = {}  # for viewers' labels
        self.published_at = 0.0
        #: each cart's latest answer to a station's call, (tick, [station, bag, d]), from its act
        self.bids: dict[int, tuple[int, list]] = {}
        self.call_pubs: dict[int, object] = {}  # pickup index -> its call and award publishers
        #: --allocation mediator: the mediator's assignments by board tick (a few, the latest), and
        #: whether a mediator is up (in lockstep the world waits for each board's answer only then)
        self.assigns: dict[int, list] = {}
        self.assign_in = threading.Event()
        self.mediator_up = threading.Event()
        self.board_pub = None
        self.assign_timeouts = 0
        self.checkpoints = Checkpointer(spec.out_dir / STATE, spec.run)
        self.resumed_from: int | None = None
        if resume:
            world = self.checkpoints.load(spec.world, self.gate)
            if world is None:
                log.info("no checkpoint %s: starting afresh", self.checkpoints.path)
            else:
                self.world, self.resumed_from = world, world.tick
                log.info(
                    "resumed from %s at tick %d with %d agents",
                    self.checkpoints.path,
                    world.tick,
                    len(world.ids),
                )

    # ------------------------------------------------------------------ callbacks
    def on_act(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            m = decode("act", sample.payload.to_bytes())
        except ProtocolError:
            return self.gate.count_rejected()
        if self.roster.carrier_of(aid) is not None:
            return self.gate.count_rejected()  # its host answers for it, nobody else
        if "bid" in m and aid in self.world:  # (kept before the action is taken: the tick may close on it)
            self.bids[aid] = (m["t"], m["bid"])
        self.gate.take(aid, m["t"], m["a"], m.get("r"))

    def on_host_act(self, sample: zenoh.Sample) -> None:
        try:
            host = self.keys.host_of(sample.key_expr)
            m = decode("hact", sample.payload.to_bytes())
        except ProtocolError:
            return self.gate.count_rejected()
        mine = self.roster.hosted_by(host)
        for aid, k, bag, d in m.get("bid", ()):  # its idle carts' answers (kept before the actions are taken)
            if aid in mine and aid in self.world:
                self.bids[aid] = (m["t"], [k, bag, d])
        self.gate.take_many(m["ids"], m["t"], m["a"], m["r"], mine)

    def on_assign(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("assign", sample.payload.to_bytes())
        except ProtocolError:
            return self.gate.count_rejected()
        a = self.assigns
        a[m["t"]] = m["to"]
        while len(a) > 8:  # (bounded: a forged stream of future ticks keeps only 8)
            a.pop(min(a), None)
        self.assign_in.set()

    def on_mediator(self, sample: zenoh.Sample) -> None:
        (self.mediator_up.set if sample.kind == zenoh.SampleKind.PUT else self.mediator_up.clear)()

    def on_alive(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            host = self.keys.host_of(sample.key_expr)
        except ProtocolError:
            return self.gate.count_rejected()
        for change in self.roster.token(aid, host, sample.kind == zenoh.SampleKind.PUT):
            if not change[1]:
                self.gate.drop(aid)
            self.membership.put(change)

    def on_monitor(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.monitor_up.set()

    def on_config(self, query: zenoh.Query) -> None:
        spec = self.spec
        query.reply(
            self.keys.config,
            encode(
                "config",
                world=spec.world.to_dict(),
                learner=spec.learner.to_dict(),
                clock=spec.clock,
                run=spec.run,
                duration=spec.duration,
                checkpoint_every=spec.checkpoint_every,
            ),
        )

    def on_command(self, query: zenoh.Query) -> None:
        try:
            m = decode("command", query.payload.to_bytes() if query.payload is not None else b"")
        except ProtocolError as e:
            self.gate.count_rejected()
            return query.reply(self.keys.command, encode("reply", ok=False, error=str(e)))
        done, box = threading.Event(), {}
        self.commands.put((m, box, done))
        # the tick loop applies it between ticks; wait (bounded) so the reply says what happened
        if not done.wait(5.0):
            box = {"ok": False, "error": "the world did not answer in 5 s"}
        query.reply(self.keys.command, encode("reply", **box))

    # ------------------------------------------------------------------ the tick cycle's driver
    def between_ticks(self) -> None:
        while True:
            try:
                aid, up, host = self.membership.get_nowait()
            except queue.Empty:
                break
            self._member(aid, up, host)
        while True:
            try:
                m, box, done = self.commands.get_nowait()
            except queue.Empty:
                return
            reply, effect = apply_command(self.world, m)
            self.cmdlog_pub.put(cmdlog_message(self.world.tick, m, reply))
            if effect in (PAUSE, RESUME):
                self.is_paused = effect == PAUSE
            elif effect == STOP:
                self.stop.set()
            box.update(reply)
            done.set()

    def _member(self, aid: int, up: bool, host: str | None, added: bool = False, quiet: bool = False) -> None:
        c = self.world.cargo
        bag = (
            c.dispatch.bag_of.get(aid) if c is not None and not up else None
        )  # (a leaving cart's bag goes back)
        what = self.roster.apply(self.world, aid, up, host, added)
        if what and not quiet:
            log.info(
                "agent %d %s at tick %d%s%s",
                aid,
                what,
                self.world.tick,
                f" on host {host}" if host else "",
                f"; its bag {bag} goes back to its pickup" if what == "left" and bag is not None else "",
            )

    def paused(self) -> bool:
        return self.is_paused

    def idle(self, period: float) -> None:
        if self.frames % self.snap_every == 0 and listened(self.snap_pub):
            self.publish_snapshot()
        self.frames += 1
        self.stop.wait(period)

    def deliver(self, sensing) -> float:
        self.gate.open(sensing.tick, sensing.ids, self.roster.alive_now())
        self.published_at = start = time.perf_counter()
        cargo = self.world.cargo
        if cargo is not None and cargo.call_tick == sensing.tick:  # the stations' calls, before the scans
            for k, bag, x, y in cargo.calls:
                self.call_pubs[k][0].put(encode("call", t=sensing.tick, s=k, bag=bag, x=x, y=y))
        if self.board_pub is not None and cargo.dispatch.board_tick == sensing.tick:  # the mediator's board
            bags, carts = cargo.dispatch.board
            if bags:
                self.board_pub.put(
                    encode(
                        "board", t=sensing.tick, bags=[list(b) for b in bags], carts=[list(c) for c in carts]
                    )
                )
        for pub, data in self.roster.scan_messages(sensing, self.epoch, self.spec.world.second_sensor):
            pub.put(data)
        self.pub_ms.append((time.perf_counter() - start) * 1e3)
        return start

    def collect(self, sensing, deadline: float) -> tuple[dict, dict]:
        gate = self.gate
        if self.clock.barrier:  # in slices, so that a stop is not held up by the wait
            while (
                not gate.wait(min(0.05, deadline - time.perf_counter()))
                and not self.stop.is_set()
                and time.perf_counter() < deadline
            ):
                pass
        else:
            gate.wait(deadline - time.perf_counter())
        last_in = gate.all_in_at if gate.all_in else time.perf_counter()
        self.wait_ms.append(max(0.0, last_in - self.published_at) * 1e3)
        actions, decisions, missing = gate.close(sensing.ids, self.clock.realtime)
        cargo = self.world.cargo
        if cargo is not None and self.bids:  # the answers that came with this tick's actions
            for aid in sorted(actions):
                b = self.bids.pop(aid, None)  # (atomic: the callbacks' thread may be adding the next)
                if b is not None:  # (an answer of another tick than the calls' is refused and counted there)
                    t, (k, bag, d) = b
                    cargo.hear(t, aid, k, bag, d)
        if (
            self.board_pub is not None
            and cargo.dispatch.board_tick == sensing.tick
            and cargo.dispatch.board[0]
        ):
            self._take_assignment(sensing.tick)
        if missing and not self.clock.realtime:
            log.info(
                "tick %d: no action from %s within %g s; not waiting on them until they answer",
                sensing.tick,
                sorted(missing),
                self.agent_timeout,
            )
        return actions, decisions

    def _take_assignment(self, tick: int) -> None:
        """The mediator's answer to this tick's board, for the tick's end: in lockstep waited for
        (up to the agent timeout, while a mediator is up), in realtime taken if it is in."""
        d = self.world.cargo.dispatch
        end = time.perf_counter() + (
            self.agent_timeout if self.clock.barrier and self.mediator_up.is_set() else 0.0
        )
        while True:
            self.assign_in.clear()
            to = self.assigns.pop(tick, None)
            if to is not None:
                d.hear_assign(tick, to)
                return
            left = end - time.perf_counter()
            if left <= 0 or self.stop.is_set():
                break
            self.assign_in.wait(min(left, 0.05))
        self.assign_timeouts += 1
        if self.clock.barrier and self.mediator_up.is_set():
            log.info(
                "tick %d: no assignment from the mediator within %g s; its bags wait",
                tick,
                self.agent_timeout,
            )

    def stepped(self, ev, decisions: dict) -> None:
        self.last_decision.update(decisions)
        g, w = self.gate, self.world
        if w.cargo is not None and ev.bags is not None and ev.bags.awarded:
            d = w.cargo.dispatch
            for bag, cart in ev.bags.awarded:
                k = d.index[d.bags[bag].pickup]
                self.call_pubs[k][1].put(encode("award", t=ev.tick, s=k, bag=bag, id=cart))
        # (built only while a monitor or a recorder listens: wire/transport.py)
        if listened(self.ev_pub):
            self.ev_pub.put(
                events_message(
                    ev,
                    decisions,
                    late=g.deadline_misses,
                    miss=g.lockstep_timeouts,
                    rej=g.rejected + self.roster.rejected,
                    obs=obstacle_count(w),
                    stale=g.stale,
                    epoch=self.epoch,
                )
            )
        self.frames += 1
        if self.frames % self.snap_every == 0 and listened(self.snap_pub):
            self.publish_snapshot()

    def publish_snapshot(self) -> None:
        self.snap_pub.put(snapshot_message(self.world, self.last_decision, self.gate.misses, self.is_paused))

    # ------------------------------------------------------------------ the run
    def _wait_for_members(self) -> None:
        """Start once the expected agents (and, with ``wait_monitor``, the monitor) are alive,
        or after join_timeout with those that are; add them in id order, as the in-process
        World does. Agents of a checkpoint that are not back have left."""
        want = self.spec.world.n_agents
        t_end = time.monotonic() + self.join_timeout
        while not self.stop.is_set() and time.monotonic() < t_end:
            if (
                len(self.roster.alive_now()) >= want
                and (self.monitor_up.is_set() or not self.wait_monitor)
                and (self.board_pub is None or self.mediator_up.is_set())
            ):
                break
            time.sleep(0.02)
        if self.wait_monitor and not self.monitor_up.is_set() and not self.stop.is_set():
            log.info(
                "no monitor after %g s: starting without one (its figures miss the first ticks)",
                self.join_timeout,
            )
        events = []
        while True:
            try:
                events.append(self.membership.get_nowait())
            except queue.Empty:
                break
        settled = Roster.settle(events)
        new = [aid for aid, _ in settled if aid not in self.world]
        self.world.add_agents(new)  # in one pass, in id order: the spots of adding them one by one
        quiet, fresh = len(settled) > 100, set(new)
        for aid, host in settled:
            self._member(aid, True, host, added=aid in fresh, quiet=quiet)
        if quiet:
            log.info("%d agents joined at tick %d (%d of them new)", len(settled), self.world.tick, len(new))
        for aid in [a for a in self.world.ids if not self.roster.routed(a)]:
            self.world.remove_agent(aid)
            log.info("agent %d of the checkpoint is not back: it left", aid)
        log.info("starting with %d of %d agents", len(self.world.ids), want)

    def run(self) -> dict:
        keys, spec, w, s = self.keys, self.spec, self.world, self.s
        decl = [
            s.declare_queryable(keys.config, self.on_config),
            s.declare_queryable(keys.command, self.on_command),
            s.declare_subscriber(keys.act_all, self.on_act),
            # a host's answers in its link's receiving task (no thread hop; one link a host, so
            # one host's answers never run at once: docs/performance.md)
            s.declare_subscriber(keys.host_act_all, direct(self.on_host_act)),
            s.liveliness().declare_subscriber(keys.alive_agent_all, self.on_alive, history=True),
            s.liveliness().declare_subscriber(keys.alive_monitor, self.on_monitor, history=True),
        ]
        self.ev_pub = s.declare_publisher(keys.events, congestion_control=BLOCK)
        self.snap_pub = s.declare_publisher(keys.snapshot, congestion_control=DROP)
        self.cmdlog_pub = s.declare_publisher(keys.cmdlog, congestion_control=DROP)
        done_pub = s.declare_publisher(keys.done, congestion_control=BLOCK)
        decl += [
            self.ev_pub,
            self.snap_pub,
            self.cmdlog_pub,
            done_pub,
            s.liveliness().declare_token(keys.alive_world),
        ]
        if w.cargo is not None:  # each pickup station's keys (the contract net, docs/protocol.md)
            for st in w.cargo.scenario.pickups:
                k = w.cargo.dispatch.index[st.name]
                self.call_pubs[k] = (
                    s.declare_publisher(keys.station_call(k), congestion_control=BLOCK),
                    s.declare_publisher(keys.station_award(k), congestion_control=BLOCK),
                )
                decl += list(self.call_pubs[k])
            if w.cargo.dispatch.allocation == "mediator":  # the mediator's board and its answers
                self.board_pub = s.declare_publisher(keys.board, congestion_control=BLOCK)
                decl += [
                    self.board_pub,
                    s.declare_subscriber(keys.assign, self.on_assign),
                    s.liveliness().declare_subscriber(keys.alive_mediator, self.on_mediator, history=True),
                ]
        try:
            self._wait_for_members()
            w = self.world
            quiet_gc()
            total = spec.total_ticks
            t0 = time.perf_counter()
            run_ticks(
                w,
                self.clock,
                self,
                self.stop,
                total,
                spec.checkpoint_every,
                lambda: self.checkpoints.save(w, self.gate, background=True),
            )
            wall = time.perf_counter() - t0
            g = self.gate
            reason = "stopped" if self.stop.is_set() and (total is None or w.tick < total) else "duration"
            done = {
                "t": w.tick,
                "digest": w.digest_bytes().hex(),
                "obs": int((~w.obs_border).sum()),  # portable: integers
                "border": int(w.obs_border.sum()),
                "late": g.deadline_misses,
                "rej": g.rejected + self.roster.rejected,  # portable: integers
                "wall": wall,
                "rss": peak_rss_mb(),
                "reason": reason,
                "miss": g.lockstep_timeouts,
                "latency_ms": percentiles(self.wait_ms),
                "publish_ms": percentiles(self.pub_ms),
                "late_arrivals": g.late_arrivals,
                "stale": g.stale,
                "resumed_from": self.resumed_from,
            }
            if w.cargo is not None:
                done["bags"] = w.cargo.figures(w.tick)
                if self.board_pub is not None:
                    log.info("the mediator answered %d boards late or not at all", self.assign_timeouts)
            self.checkpoints.save(w, self.gate)
            done_pub.put(encode("done", **done))
            log.info("done at tick %d (%s)", w.tick, reason)
            # The router stays up until the learners are gone: their final reports reach the
            # monitor through it (a host of 1,000 learners sends 1,000, and a router that closed
            # right after the done lost most of them), bounded by DONE_LINGER_S (wire/messages.py).
            t_end = time.monotonic() + (DONE_LINGER_S if reason == "duration" else 2.0)
            while self.roster.alive_now() and time.monotonic() < t_end:
                time.sleep(0.05)
            time.sleep(0.2)  # let the done message (and the last reports) leave before the session closes
            return done
        finally:
            self.roster.close()
            for d in decl:
                d.undeclare()


def percentiles(xs) -> dict:
    """p50 / p99 / max of a sample, in the sample's unit (rounded to 0.01)."""
    v = sorted(xs)
    if not v:
        return {"p50": None, "p99": None, "max": None}
    return {
        "p50": round(v[min(len(v) - 1, int(0.5 * len(v)))], 2),
        "p99": round(v[min(len(v) - 1, int(0.99 * len(v)))], 2),
        "max": round(v[-1], 2),
    }


def main(argv: list[str] | None = None) -> int:
    """`python -m fleet.world.node --spec config.json --listen tcp/127.0.0.1:7447` (world/options.py)."""

    a = parser("fleet-world", __doc__.splitlines()[0], (SPEC, *OPTIONS)).parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")
    stop = stop_on_signals()
    watch_parent(stop)
    try:
        serve(spec_from_dict(json.loads(a.spec.read_text())), a, stop)
    except (FleetError, OSError, ValueError) as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        return 2
    return 0


def serve(spec: RunSpec, a, stop: threading.Event) -> dict:
    """Open the world's session (router) and run the world until the end, options ``a`` as
    parsed from world/options.py."""

    conf = make_config("router", listen=[a.listen] if a.listen else None, config_file=a.zenoh_config)
    recorder = _start_recorder(spec, a) if getattr(a, "record", False) else None  # (before the session opens)
    try:
        with open_session(conf) as session:
            # (a recording covers every tick: the first waits for the recorder, as for --wait-monitor)
            return WorldNode(
                spec,
                session,
                stop,
                a.join_timeout,
                a.agent_timeout,
                a.resume,
                a.wait_monitor or recorder is not None,
                admission(spec.world.n_agents, a.admit_ids),
            ).run()
    finally:
        if recorder is not None:
            _end_recorder(recorder)


def _start_recorder(spec: RunSpec, a):
    """`fleet world --record`: a monitor process of the world's own, recording to its --out."""

    if a.zenoh_config is not None:
        raise FleetError(
            "--record with --zenoh-config: run `fleet monitor --record` with the monitor's own "
            "configuration instead"
        )
    out = spec.out_dir
    out.mkdir(parents=True, exist_ok=True)
    log_file = open_log(out / "recorder.log")
    cmd = [
        sys.executable,
        "-m",
        "fleet.monitor.node",
        "--connect",
        loopback_of(a.listen),
        "--run",
        spec.run,
        "--out",
        str(out),
        "--record",
        "--connect-timeout",
        "30",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "FLEET_PARENT_PID": str(os.getpid())}
    p = subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )
    log.info("recording to %s (monitor process %d, log %s)", out / "run.mcap", p.pid, out / "recorder.log")
    return p, log_file


def _end_recorder(rec) -> None:
    """The world is done: its recorder writes the end of the file, then goes (bounded)."""

    p, log_file = rec
    try:
        p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    log_file.close()


if __name__ == "__main__":
    raise SystemExit(main())
