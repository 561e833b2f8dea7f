"""The world process: the authoritative World behind Zenoh (router mode).

Each tick it publishes one ``sense`` message per deciding agent, collects the ``act``
messages, steps the World and publishes the tick's ``events``. Lockstep waits for the
action of every live agent (an agent whose liveliness token disappears is no longer
waited on; one that is alive but silent is waited on at most ``agent_timeout``).
Realtime ticks at the tick rate on the wall clock; an action that arrives after its tick's
deadline is a deadline miss and is applied at the next tick if no fresher one came; a
deciding agent with no action keeps going. Membership: ticking starts once the expected
agents are alive (or after ``join_timeout`` with those that are); agents may join and
leave at any time. Callbacks only decode, count and hand over; the tick loop owns the World.
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import queue
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import zenoh
from fleet.wire.errors import CommandError, ConfigError, FleetError, ProtocolError
from fleet.wire.keys import Keys
from fleet.wire.messages import FLAG_RESPAWNED, decode, encode
from fleet.wire.spec import RunSpec, spec_from_dict
from fleet.wire.transport import make_config, open_session
from fleet.world.sim import World, _ragged, state_packed

from fleet.runtime import peak_rss_mb, quiet_gc, stop_on_signals, watch_parent

log = logging.getLogger("fleet.world")

SNAPSHOT_HZ = 10.0
#: Realtime: the share of a tick's period the world waits for actions; the rest is for
#: stepping and publishing the events (about 0.3 ms with 25 agents).
DEADLINE_FRACTION = 0.95


class WorldNode:
    """The world's side of the protocol. ``run()`` blocks until the run ends or ``stop``."""

    STATE = "world-state.msgpack"

    def __init__(self, spec: RunSpec, session: zenoh.Session, stop: threading.Event,
                 join_timeout: float = 30.0, agent_timeout: float = 2.0, resume: bool = False,
                 wait_monitor: bool = False) -> None:
        self.spec = spec
        self.s = session
        self.stop = stop
        self.keys = Keys(spec.run)
        self.join_timeout = join_timeout
        self.agent_timeout = agent_timeout
        # wait_monitor: the first tick waits for the monitor's token too (within join_timeout),
        # so that a monitor slower to start than the agents does not miss the first ticks
        self.wait_monitor = wait_monitor
        self.monitor_up = threading.Event()
        self.world = World(spec.world, agent_ids=[])
        # A new epoch per world process: after a restart, receivers take its ticks afresh.
        self.epoch = int.from_bytes(os.urandom(6), "little")
        self.state_path = spec.out_dir / self.STATE
        self.lock = threading.Lock()
        self.alive: set[int] = set()
        self.membership: queue.SimpleQueue = queue.SimpleQueue()  # (aid, alive?)
        self.commands: queue.SimpleQueue = queue.SimpleQueue()    # (query, message)
        # the tick being collected
        self.tick_now = -1
        self.closed = True
        self.expect: set[int] = set()
        self.acts: dict[int, tuple[int, float | None]] = {}
        self.late_actions: dict[int, int] = {}
        self.answered: dict[int, int] = {}  # the last tick each agent's action was taken for
        # lockstep: agents that let a tick time out are not waited on again until they answer
        # (a frozen cart costs the fleet one timeout, not one per tick)
        self.unresponsive: set[int] = set()
        self.all_in = threading.Event()
        self.all_in_at = 0.0  # when the last expected action of the tick came in
        # counters
        self.rejected = 0
        self.late = 0        # realtime: deciding agent-ticks with no action by the deadline
        self.late_arrivals = 0  # actions that came after their deadline (applied next tick)
        self.stale = 0          # actions that came too late even for that (more than 2 ticks)
        self.timeouts = 0    # lockstep: agent-ticks given up on (alive but silent)
        self.pubs: dict[int, zenoh.Publisher] = {}
        # who carries each agent: None for its own process, else a learner host's id. ``route``
        # is the callbacks' view (from liveliness), ``carrier`` the tick loop's (publishers)
        self.route: dict[int, str | None] = {}
        self.route_sets: dict[str, set[int]] = {}  # host -> the agents it answers for (callbacks' view)
        self.carrier: dict[int, str | None] = {}
        self.host_pubs: dict[str, zenoh.Publisher] = {}
        self.host_members: dict[str, set[int]] = {}
        # per tick: ms from the tick's start to the last action in (or to the deadline), and
        # ms spent publishing the scans; the last 100,000 ticks
        self.wait_ms: collections.deque = collections.deque(maxlen=100_000)
        self.pub_ms: collections.deque = collections.deque(maxlen=100_000)
        self.paused = False
        self.last_decision: dict[int, tuple[int, float | None]] = {}  # for viewers' labels
        self.agent_misses: collections.Counter = collections.Counter()  # realtime misses per agent
        self.resumed_from: int | None = None
        self._writer: threading.Thread | None = None
        if resume:
            self._resume()

    # ------------------------------------------------------------------ checkpoints
    def _resume(self) -> None:
        """Continue from the world's own last checkpoint (obstacles, poses, tick, counters)."""
        if not self.state_path.exists():
            log.info("no checkpoint %s: starting afresh", self.state_path)
            return
        try:
            st = msgpack.unpackb(self.state_path.read_bytes(), raw=False)
            if not isinstance(st, dict) or st.get("run") != self.spec.run:
                raise ConfigError(f"{self.state_path} is not a checkpoint of run {self.spec.run}")
            self.world = World.from_state(self.spec.world, st["world"])
            c = st["counters"]
            self.late, self.rejected, self.timeouts = int(c["late"]), int(c["rejected"]), int(c["timeouts"])
            self.late_arrivals, self.stale = int(c["late_arrivals"]), int(c["stale"])
        except ConfigError:
            raise
        except Exception as e:  # noqa: BLE001 - a corrupt file, whatever the way
            raise ConfigError(f"cannot resume from {self.state_path}: {type(e).__name__}: {e}") from None
        self.resumed_from = self.world.tick
        log.info("resumed from %s at tick %d with %d agents", self.state_path, self.world.tick, len(self.world.ids))

    def save_state(self, background: bool = False) -> None:
        """Checkpoint the world atomically (temp file, fsync, rename). ``background``: the tick
        loop only takes the state; a thread writes it (skipped if the last write is not done)."""
        if background:
            if self._writer is not None and self._writer.is_alive():
                return
            st = self._state()
            self._writer = threading.Thread(target=self._write_state, args=(st,), name="world-ckpt", daemon=True)
            self._writer.start()
            return
        if self._writer is not None:
            self._writer.join()
        self._write_state(self._state())

    def _state(self) -> dict:
        # numpy copies here, in the tick loop; lists and bytes in the writer
        return {"v": 1, "run": self.spec.run, "world": self.world.to_state(lists=False),
                "counters": {"late": self.late, "rejected": self.rejected, "timeouts": self.timeouts,
                             "late_arrivals": self.late_arrivals, "stale": self.stale}}

    def _write_state(self, st: dict) -> None:
        st = {**st, "world": state_packed(st["world"])}
        tmp = self.state_path.with_name(f".{self.STATE}.{os.getpid()}.tmp")
        self.state_path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(msgpack.packb(st, use_bin_type=True))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.state_path)

    # ------------------------------------------------------------------ callbacks
    def on_act(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            m = decode("act", sample.payload.to_bytes())
        except ProtocolError:
            with self.lock:
                self.rejected += 1
            return
        with self.lock:
            if self.route.get(aid) is not None:
                self.rejected += 1  # its host answers for it, nobody else
                return
            self._take(aid, m["t"], m["a"], m.get("r"))

    def on_host_act(self, sample: zenoh.Sample) -> None:
        """One learner host's actions for its agents: each taken as if its agent sent it."""
        try:
            host = self.keys.host_of(sample.key_expr)
            m = decode("hact", sample.payload.to_bytes())
        except ProtocolError:
            with self.lock:
                self.rejected += 1
            return
        with self.lock:
            t, route, ids = m["t"], self.route, m["ids"]
            if t == self.tick_now and not self.closed:
                # the usual case, at C speed: this tick's first answer for agents all of this host
                idset = set(ids)
                if (len(idset) == len(ids) and idset <= self.route_sets.get(host, set())
                        and idset <= self.expect and idset.isdisjoint(self.acts)):
                    self.acts.update(zip(ids, zip(m["a"], m["r"])))
                    self.answered.update(dict.fromkeys(ids, t))
                    if self.unresponsive:
                        self.unresponsive -= idset
                    if len(self.acts) >= len(self.expect):
                        self.all_in_at = time.perf_counter()
                        self.all_in.set()
                    return
            for aid, a, r in zip(ids, m["a"], m["r"]):
                if route.get(aid) != host:
                    self.rejected += 1  # not an agent of this host
                else:
                    self._take(aid, t, a, r)

    def _take(self, aid: int, t: int, a: int, r: float | None) -> None:
        """Take agent ``aid``'s action ``a`` for tick ``t`` (the lock is held)."""
        if aid in self.unresponsive and t >= self.tick_now - 2:
            self.unresponsive.discard(aid)  # it answers again: wait for it from the next tick
        if t == self.tick_now and not self.closed:
            if aid in self.expect and aid not in self.acts:
                self.acts[aid] = (a, r)
                self.answered[aid] = t
                if len(self.acts) >= len(self.expect):
                    self.all_in_at = time.perf_counter()
                    self.all_in.set()
            else:
                self.rejected += 1  # a duplicate, or an agent that was not asked this tick
        elif t > self.tick_now or aid not in self.world._slot:
            self.rejected += 1  # a future tick, or an agent that is not in the world
        elif self.tick_now - 2 <= t and t > self.answered.get(aid, -1):
            # its first answer for a tick already stepped: applied at the next tick
            self.answered[aid] = t
            self.late_arrivals += 1
            self.late_actions[aid] = a
        elif t <= self.answered.get(aid, -1):
            self.rejected += 1  # a repeat of an action already taken
        else:
            self.stale += 1  # an answer too late to apply: not malformed, just old

    def on_alive(self, sample: zenoh.Sample) -> None:
        """An agent's token: ``alive/agent/<id>`` (its own process) or
        ``alive/agent/<id>/host/<hid>`` (carried by a learner host)."""
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            host = self.keys.host_of(sample.key_expr)
        except ProtocolError:
            with self.lock:
                self.rejected += 1
            return
        up = sample.kind == zenoh.SampleKind.PUT
        with self.lock:
            if up:
                self.alive.add(aid)
                old = self.route.get(aid)
                if old is not None:
                    self.route_sets.get(old, set()).discard(aid)
                self.route[aid] = host
                if host is not None:
                    self.route_sets.setdefault(host, set()).add(aid)
            elif aid in self.route and self.route[aid] != host:
                return  # the token of a carrier the agent already moved away from
            else:
                self.alive.discard(aid)
                self.route.pop(aid, None)
                if host is not None:
                    self.route_sets.get(host, set()).discard(aid)
                if aid in self.expect and aid not in self.acts:
                    self.expect.discard(aid)
                    if len(self.acts) >= len(self.expect):
                        self.all_in_at = time.perf_counter()
                        self.all_in.set()
        self.membership.put((aid, up, host))

    def on_config(self, query: zenoh.Query) -> None:
        spec = self.spec
        query.reply(self.keys.config, encode(
            "config", world=spec.world.to_dict(), learner=spec.learner.to_dict(),
            clock=spec.clock, run=spec.run, duration=spec.duration,
            checkpoint_every=spec.checkpoint_every))

    def on_command(self, query: zenoh.Query) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            m = decode("command", payload)
        except ProtocolError as e:
            with self.lock:
                self.rejected += 1
            query.reply(self.keys.command, encode("reply", ok=False, error=str(e)))
            return
        done = threading.Event()
        box: dict = {}
        self.commands.put((m, box, done))
        # the tick loop applies it between ticks; wait (bounded) so the reply says what happened
        if done.wait(5.0):
            query.reply(self.keys.command, encode("reply", **box))
        else:
            query.reply(self.keys.command, encode("reply", ok=False, error="the world did not answer in 5 s"))

    # ------------------------------------------------------------------ tick loop parts
    def _apply_membership(self) -> None:
        while True:
            try:
                    aid, up, host = self.membership.get_nowait()
            except queue.Empty:
                return
            self._set_member(aid, up, host)

    def _set_member(self, aid: int, up: bool, host: str | None) -> None:
        w = self.world
        if up:
            if aid not in w._slot:
                w.add_agent(aid)
                log.info("agent %d joined at tick %d%s", aid, w.tick, f" on host {host}" if host else "")
            elif self.carrier.get(aid, -1) == host:
                return
            self._unroute(aid)
            self.carrier[aid] = host
            if host is None:
                self.pubs[aid] = self.s.declare_publisher(
                    self.keys.sense(aid), congestion_control=zenoh.CongestionControl.BLOCK)
            else:
                members = self.host_members.setdefault(host, set())
                if not members:
                    self.host_pubs[host] = self.s.declare_publisher(
                        self.keys.host_sense(host), congestion_control=zenoh.CongestionControl.BLOCK)
                members.add(aid)
        elif aid in w._slot and self.carrier.get(aid, -1) == host:
            w.remove_agent(aid)
            self._unroute(aid)
            log.info("agent %d left at tick %d", aid, w.tick)

    def _unroute(self, aid: int) -> None:
        """Undeclare whatever carried agent ``aid``'s scans (its publisher, or its share of a host's)."""
        host = self.carrier.pop(aid, -1)
        if host is None:
            pub = self.pubs.pop(aid, None)
            if pub is not None:
                pub.undeclare()
        elif host != -1:
            members = self.host_members.get(host, set())
            members.discard(aid)
            if not members:
                self.host_members.pop(host, None)
                pub = self.host_pubs.pop(host, None)
                if pub is not None:
                    pub.undeclare()

    def _apply_commands(self) -> None:
        w = self.world
        while True:
            try:
                m, box, done = self.commands.get_nowait()
            except queue.Empty:
                return
            cmd = m["cmd"]
            try:
                if cmd == "add_obstacle":
                    if "x" not in m or "y" not in m:
                        raise CommandError("add_obstacle needs x and y")
                    box["result"] = {"id": w.add_obstacle(m["x"], m["y"], m.get("r"))}
                elif cmd == "remove_obstacle":
                    box["result"] = {"id": w.remove_obstacle(m.get("id"), m.get("x"), m.get("y"))}
                elif cmd == "resize":
                    if "w" not in m or "h" not in m:
                        raise CommandError("resize needs w and h")
                    box["result"] = w.resize(m["w"], m["h"])
                elif cmd == "pause":
                    self.paused = True
                elif cmd == "resume":
                    self.paused = False
                elif cmd == "stop":
                    self.stop.set()
                box["ok"] = True
            except CommandError as e:
                box.update(ok=False, error=str(e))
            done.set()

    def on_monitor(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.monitor_up.set()

    def _wait_for_members(self) -> None:
        """Start once the expected agents (and, with ``wait_monitor``, the monitor) are alive,
        or after join_timeout with those that are."""
        want = self.spec.world.n_agents
        t_end = time.monotonic() + self.join_timeout
        while not self.stop.is_set() and time.monotonic() < t_end:
            with self.lock:
                if len(self.alive) >= want and (self.monitor_up.is_set() or not self.wait_monitor):
                    break
            time.sleep(0.02)
        if self.wait_monitor and not self.monitor_up.is_set() and not self.stop.is_set():
            log.info("no monitor after %g s: starting without one (its figures will miss the first ticks)",
                     self.join_timeout)
        # Add the agents present now in id order, as the in-process World does.
        present: dict[int, tuple[bool, str | None]] = {}
        while True:
            try:
                aid, up, host = self.membership.get_nowait()
            except queue.Empty:
                break
            if up or present.get(aid, (False, host))[1] == host:
                present[aid] = (up, host)
        for aid in sorted(a for a, (up, _) in present.items() if up):
            self._set_member(aid, True, present[aid][1])
        for aid in [a for a in self.world.ids if a not in self.carrier]:
            self.world.remove_agent(aid)  # restored from the checkpoint, but not back: it left
            log.info("agent %d of the checkpoint is not back: it left", aid)
        log.info("starting with %d of %d agents", len(self.world.ids), want)

    def _publish_scans(self) -> tuple:
        """Sense the current tick and send every deciding agent its scan: one ``sense`` message
        per agent with its own process, one ``hsense`` per learner host.
        Returns (sensing, time the publishing began, time it ended)."""
        w = self.world
        sensing = w.sense()
        with self.lock:
            self.tick_now = sensing.tick
            self.acts = {}
            self.expect = {aid for aid in sensing.ids if aid in self.alive and aid not in self.unresponsive}
            self.closed = False
            self.all_in.clear()
            if not self.expect:
                self.all_in_at = time.perf_counter()
                self.all_in.set()
        start = time.perf_counter()
        hosted: dict[str, list[int]] = {}  # host -> rows of its agents in the sensing order
        carrier = self.carrier
        flags = [FLAG_RESPAWNED if r else 0 for r in sensing.respawned]
        for k, aid in enumerate(sensing.ids):
            host = carrier.get(aid)
            if host is None:
                self.pubs[aid].put(encode("sense", t=sensing.tick, b=sensing.bearings[k], d=sensing.distances[k],
                                          f=flags[k], e=self.epoch))
            else:
                rows = hosted.get(host)
                if rows is None:
                    rows = hosted[host] = []
                rows.append(k)
        bounds = sensing.bounds
        for host, rows in hosted.items():
            if rows[-1] - rows[0] + 1 == len(rows):  # contiguous (a host of consecutive ids): slices
                lo, hi = int(bounds[rows[0]]), int(bounds[rows[-1] + 1])
                b, d = sensing.flat_b[lo:hi], sensing.flat_d[lo:hi]
                n = np.diff(bounds[rows[0]:rows[-1] + 2])
            else:
                r = np.array(rows)
                n = bounds[r + 1] - bounds[r]
                _, idx = _ragged(bounds[r], n)
                b, d = sensing.flat_b[idx], sensing.flat_d[idx]
            self.host_pubs[host].put(encode("hsense", t=sensing.tick, ids=[sensing.ids[k] for k in rows],
                                            n=n.tolist(), b=b.astype("<f8").tobytes(), d=d.astype("<f8").tobytes(),
                                            f=[flags[k] for k in rows], e=self.epoch))
        return sensing, start, time.perf_counter()

    def publish_snapshot(self, pub: zenoh.Publisher) -> None:
        snap = self.world.snapshot()
        last = self.last_decision
        snap["agents"]["action"] = [last.get(a, (None, None))[0] for a in snap["agents"]["id"]]
        snap["agents"]["reward"] = [last.get(a, (None, None))[1] for a in snap["agents"]["id"]]
        snap["agents"]["misses"] = [self.agent_misses.get(a, 0) for a in snap["agents"]["id"]]
        snap["paused"] = self.paused
        pub.put(encode("snapshot", **snap))

    def run(self) -> dict:
        keys, spec, w = self.keys, self.spec, self.world
        s = self.s
        cfg_q = s.declare_queryable(keys.config, self.on_config)
        cmd_q = s.declare_queryable(keys.command, self.on_command)
        act_sub = s.declare_subscriber(keys.act_all, self.on_act)
        host_sub = s.declare_subscriber(keys.host_act_all, self.on_host_act)
        live_sub = s.liveliness().declare_subscriber(keys.alive_agent_all, self.on_alive, history=True)
        mon_sub = s.liveliness().declare_subscriber(keys.alive_monitor, self.on_monitor, history=True)
        ev_pub = s.declare_publisher(keys.events, congestion_control=zenoh.CongestionControl.BLOCK)
        snap_pub = s.declare_publisher(keys.snapshot, congestion_control=zenoh.CongestionControl.DROP)
        done_pub = s.declare_publisher(keys.done, congestion_control=zenoh.CongestionControl.BLOCK)
        token = s.liveliness().declare_token(keys.alive_world)
        try:
            self._wait_for_members()
            quiet_gc()
            total = spec.total_ticks
            realtime = spec.clock == "realtime"
            period = 1.0 / spec.world.tick_rate
            snap_every = max(1, int(round(spec.world.tick_rate / SNAPSHOT_HZ)))
            t0 = time.perf_counter()
            n = 0
            ahead = None  # realtime: the next tick's scans, published before the tick starts
            while not self.stop.is_set() and (total is None or w.tick < total):
                if ahead is None:
                    self._apply_membership()
                    self._apply_commands()
                    if self.paused:
                        if n % snap_every == 0:
                            self.publish_snapshot(snap_pub)
                        n += 1
                        self.stop.wait(period)
                        t0 = time.perf_counter() - w.tick * period  # realtime resumes without a burst
                        continue
                    ahead = self._publish_scans()
                sensing, pub_start, published = ahead
                ahead = None
                if realtime and n == 0:
                    # The first tick is a barrier, as in lockstep (up to agent_timeout): the first
                    # message each way warms every route and code path (the start-up misses it
                    # removes are measured in docs/protocol.md); the clock starts when it is in.
                    t_end = time.perf_counter() + self.agent_timeout
                    while not self.all_in.wait(0.05) and not self.stop.is_set() and time.perf_counter() < t_end:
                        pass  # (in slices: a stop during the barrier is not held up by it)
                    t0 = time.perf_counter()
                elif realtime:
                    # the deadline runs from the tick's start on the clock (or from the scans,
                    # if they went out late): scans published ahead give the agents the slack
                    deadline = max(t0 + n * period, pub_start) + DEADLINE_FRACTION * period
                    self.all_in.wait(max(0.0, deadline - time.perf_counter()))
                elif not self.all_in.wait(self.agent_timeout):
                    with self.lock:
                        silent = self.expect.difference(self.acts)
                        self.timeouts += len(silent)
                        self.unresponsive |= silent
                    log.info("tick %d: no action from %s within %g s; not waiting on them until they answer",
                             sensing.tick, sorted(silent), self.agent_timeout)
                now = time.perf_counter()
                # sense-to-action latency: until the last action came in (or until the deadline)
                last_in = self.all_in_at if self.all_in.is_set() else now
                self.wait_ms.append((max(last_in, pub_start) - pub_start) * 1e3)
                self.pub_ms.append((published - pub_start) * 1e3)
                with self.lock:
                    self.closed = True
                    got = self.acts
                    if realtime and len(got) < len(self.expect):
                        missed = self.expect.difference(got)
                        self.late += len(missed)
                        self.agent_misses.update(missed)
                    actions = {aid: a for aid, (a, _) in got.items()}
                    for aid in sensing.ids:
                        if aid not in actions and aid in self.late_actions:
                            actions[aid] = self.late_actions.pop(aid)
                    self.late_actions.clear()
                ev = w.step(actions)
                n += 1
                if w.tick % spec.checkpoint_every == 0:
                    self.save_state(background=True)
                if realtime and not self.stop.is_set() and (total is None or w.tick < total):
                    # Pipelining: sense and publish the next tick now, before the events and the
                    # wait for its start, so the agents work while the world would sleep.
                    # Membership and commands apply first, as at the top of the loop.
                    self._apply_membership()
                    self._apply_commands()
                    if not self.paused:
                        ahead = self._publish_scans()
                self.last_decision.update(got)
                rewards = [got[aid][1] if aid in got else None for aid in ev.decided]
                ev_pub.put(encode(
                    "events", t=ev.tick, dec=ev.decided, col=ev.collided, ent=ev.entered, left=ev.left,
                    mv=ev.moved, step=ev.step, rw=rewards, late=self.late, miss=self.timeouts,
                    rej=self.rejected, obs=int((~w.obs_border).sum()), alive=len(w.ids), stale=self.stale,
                    e=self.epoch))
                if n % snap_every == 0:
                    self.publish_snapshot(snap_pub)
                if realtime:
                    nxt = t0 + n * period
                    delay = nxt - time.perf_counter()
                    if delay > 0:
                        self.stop.wait(delay)
                    elif delay < -10 * period:
                        t0 = time.perf_counter() - n * period  # far behind: do not burst to catch up
            wall = time.perf_counter() - t0
            reason = "stopped" if self.stop.is_set() and (total is None or w.tick < total) else "duration"
            done = {"t": w.tick, "digest": w.digest_bytes().hex(), "obs": int((~w.obs_border).sum()),
                    "border": int(w.obs_border.sum()), "late": self.late, "rej": self.rejected,
                    "wall": wall, "rss": peak_rss_mb(), "reason": reason, "miss": self.timeouts,
                    "latency_ms": percentiles(self.wait_ms), "publish_ms": percentiles(self.pub_ms),
                    "late_arrivals": self.late_arrivals, "stale": self.stale, "resumed_from": self.resumed_from}
            self.save_state()
            done_pub.put(encode("done", **done))
            log.info("done at tick %d (%s)", w.tick, reason)
            time.sleep(0.2)  # let the done message leave before the session closes
            return done
        finally:
            token.undeclare()
            live_sub.undeclare()
            mon_sub.undeclare()
            act_sub.undeclare()
            host_sub.undeclare()
            cmd_q.undeclare()
            cfg_q.undeclare()
            for pub in [*self.pubs.values(), *self.host_pubs.values()]:
                pub.undeclare()


def percentiles(xs) -> dict:
    """p50 / p99 / max of a sample, in the sample's unit (rounded to 0.01)."""
    v = sorted(xs)
    if not v:
        return {"p50": None, "p99": None, "max": None}
    def q(f: float) -> float:
        return round(v[min(len(v) - 1, int(f * len(v)))], 2)
    return {"p50": q(0.5), "p99": q(0.99), "max": round(v[-1], 2)}


def run(spec: RunSpec, conf: zenoh.Config, stop: threading.Event | None = None,
        join_timeout: float = 30.0, agent_timeout: float = 2.0, resume: bool = False,
        wait_monitor: bool = False) -> dict:
    """Open the world's session (router) and run the world until the end."""
    stop = stop or threading.Event()
    with open_session(conf) as session:
        return WorldNode(spec, session, stop, join_timeout, agent_timeout, resume, wait_monitor).run()


def main(argv: list[str] | None = None) -> int:
    """`python -m world.node --spec config.json --listen tcp/127.0.0.1:7447` (used by fleet run)."""
    p = argparse.ArgumentParser(prog="fleet-world", description=__doc__.splitlines()[0])
    p.add_argument("--spec", required=True, help="the run's config.json (RunSpec)")
    p.add_argument("--listen", action="append", default=[], help="zenoh endpoint to listen on")
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--join-timeout", type=float, default=30.0)
    p.add_argument("--agent-timeout", type=float, default=2.0)
    p.add_argument("--resume", action="store_true", help="continue from the run's world checkpoint, if any")
    p.add_argument("--wait-monitor", action="store_true",
                   help="the first tick also waits for the monitor (within --join-timeout)")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")
    stop = stop_on_signals()
    watch_parent(stop)
    try:
        import json
        spec = spec_from_dict(json.loads(Path(a.spec).read_text()))
        conf = make_config("router", listen=a.listen or None, config_file=a.zenoh_config)
        run(spec, conf, stop, a.join_timeout, a.agent_timeout, a.resume, a.wait_monitor)
    except (FleetError, OSError, ValueError) as e:
        sys.stderr.write(f"fleet world: error: {e}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
