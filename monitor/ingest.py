"""The monitor's ingestion rules: which messages count, and how. Pure (no Zenoh), thread-safe.

The monitor process hands every message it receives to an ``Ingest``; the rules are here, with
unit tests of their own (docs/protocol.md, "What receivers refuse beyond the schema"):

- **events** come one tick at a time, in order. A new world epoch after a first one is a
  restarted world replaying from its checkpoint: ticks already counted are skipped (counted
  once), and the ticks the monitor never saw are counted in ``events_missed``. A monitor whose
  first tick is not 0 came up late and counts the ticks before it the same way. Anything else
  out of sequence (a repeat, a gap, a forgery) is rejected.
- **reports** of an agent the monitor has not seen alive are held until its token appears (at
  most ``MAX_HELD``), then taken; a report older than the agent's last, or far ahead of the
  world, is rejected (a restarted learner's first report, with 0 steps, is taken).
- **done** counts only for this run's ticks: not for an earlier tick than the events it has.
"""

from __future__ import annotations

import logging
import threading

from fleet.monitor.metrics import Metrics
from fleet.monitor.summary import build_summary, run_digest
from fleet.wire.errors import ProtocolError
from fleet.wire.messages import MAX_TICK_JUMP, decode, ends_this_run

log = logging.getLogger("fleet.monitor")

#: Most reports held for agents not (yet) seen alive.
MAX_HELD = 10_000


class Ingest:
    def __init__(self, metrics: Metrics) -> None:
        self.metrics = metrics
        self.tick_rate = metrics.tick_rate
        self._lock = threading.Lock()      # reports and tokens may race: one lock for both
        self.last: dict = {}               # the latest events message taken ({}: none yet)
        self.epoch: int | None = None      # the world process's, from its events
        self.events_missed = 0             # world ticks this monitor never saw
        self._replaying = False            # a restarted world (or monitor): re-sync on the next tick
        self.rejected = 0
        self.reports: dict[int, dict] = {}
        self.held: dict[int, dict] = {}    # reports of agents never seen alive
        self.known: set[int] = set()       # every agent ever seen alive
        self.alive: set[int] = set()
        self.done: dict | None = None

    def resumed(self, rejected: int, events_missed: int) -> None:
        """Continue a monitor that died (its metrics were restored into ``self.metrics``)."""
        self.rejected, self.events_missed = rejected, events_missed
        if self.metrics.last_tick >= 0:
            self.last = {"t": self.metrics.last_tick}
        self._replaying = True

    # ------------------------------------------------------------------ events
    def event(self, data: bytes) -> bool:
        """One ``events`` message; True if it was aggregated."""
        try:
            e = decode("events", data)
        except ProtocolError:
            self.rejected += 1
            return False
        t, last = e["t"], self.last
        ep = e.get("e")
        if ep is not None and ep != self.epoch:
            if self.epoch is not None:
                self._replaying = True  # a restarted world: it replays from its checkpoint
            self.epoch = ep
        if self._replaying and last and t <= last["t"] and last["t"] - t <= MAX_TICK_JUMP:
            return False  # ticks already counted (a world replaying them): counted once
        if self._replaying and last and 0 < t - last["t"] <= MAX_TICK_JUMP:
            self.events_missed += t - last["t"] - 1  # resumed: the ticks it was down for
            self._replaying = False
        elif last and not (t == last["t"] + 1 or last["t"] - t > MAX_TICK_JUMP):
            self.rejected += 1  # the world's ticks come one by one: a repeat, a gap or a forgery
            return False
        if not last and 0 < t <= MAX_TICK_JUMP:
            self.events_missed += t  # the first tick this monitor sees is not the run's first
            log.warning("joined at tick %d: the figures miss ticks 0-%d", t, t - 1)
        m = self.metrics
        m.record_tick(t, e["dec"], e["col"], e["ent"], e["left"], e["mv"], e["step"], e["alive"])
        if len(e["rw"]) == len(e["dec"]):
            m.record_rewards(t, e["dec"], e["rw"])
        self.last = e
        return True

    # ------------------------------------------------------------------ learners
    def report(self, aid: int, data: bytes) -> None:
        """Agent ``aid``'s ``report`` message."""
        try:
            m = decode("report", data)
        except ProtocolError:
            self.rejected += 1
            return
        with self._lock:
            before, held, last = self.reports.get(aid), self.held.get(aid), self.last
            if (last and m["t"] > last["t"] + 10 * self.tick_rate + 1000) or (
                    held is not None and m["t"] < held["t"] and m["steps"] > 0):
                self.rejected += 1  # ahead of the world by far, or older than the one held
            elif before is None and aid not in self.known:
                if aid in self.held or len(self.held) < MAX_HELD:
                    self.held[aid] = m  # not (yet) a member: held until its token shows up
                else:
                    self.rejected += 1
            elif before is not None and (m["t"] - before["t"] > MAX_TICK_JUMP
                                         or (m["t"] < before["t"] and m["steps"] > 0)):
                self.rejected += 1  # older than its last report, or absurdly ahead
            else:
                self.reports[aid] = m

    def token(self, aid: int, up: bool) -> None:
        """Agent ``aid``'s liveliness token appeared (``up``) or disappeared."""
        with self._lock:
            if up:
                self.alive.add(aid)
                self.known.add(aid)
                held = self.held.pop(aid, None)
                if held is not None and aid not in self.reports:
                    self.reports[aid] = held
            else:
                self.alive.discard(aid)

    def finals_in(self, expected: set[int]) -> bool:
        """Whether every agent of ``expected`` has sent its final report."""
        with self._lock:
            return expected <= {aid for aid, r in self.reports.items() if r.get("final")}

    def members(self) -> set[int]:
        """The agents whose final report the end of the run waits for."""
        with self._lock:
            return set(self.alive) | set(self.reports)

    # ------------------------------------------------------------------ the end
    def done_message(self, data: bytes) -> bool:
        """The world's ``done``; True if it ends this run."""
        try:
            m = decode("done", data)
        except ProtocolError:
            self.rejected += 1
            return False
        last = self.last.get("t", -1) if self.last else -1
        if not ends_this_run(m["t"], last):
            self.rejected += 1  # the end of some other run
            return False
        self.done = m
        return True

    def rejected_total(self) -> int:
        """Messages refused anywhere in the fleet: here (held reports of agents never seen
        count), in the world (its events say) and in the learners (their reports say)."""
        with self._lock:
            learners = sum(r.get("rej", 0) for r in self.reports.values())
            held = len(self.held)
        return self.rejected + held + self.last.get("rej", 0) + learners

    # ------------------------------------------------------------------ figures
    def status(self, run: str, cfg: dict, backlog: int = 0) -> dict:
        """The ``status`` reply (docs/protocol.md): the run's figures so far."""
        t, last = self.metrics.total, self.last
        return {
            "run": run,
            "tick": int(self.metrics.last_tick + 1),
            "sim_seconds": round((self.metrics.last_tick + 1) / self.tick_rate, 3),
            "agents_alive": len(self.alive),
            "obstacles": int(last.get("obs", cfg["world"]["n_obstacles"])),
            "collisions": t.collisions,
            "collision_events": t.collision_events,
            "leaves": t.leaves,
            "distance": round(t.distance, 6),
            "collisions_per_distance": round(t.collisions_per_distance, 6),
            "deadline_misses": int(last.get("late", 0)),
            "lockstep_timeouts": int(last.get("miss", 0)),
            "stale_actions": int(last.get("stale", 0)),
            "rejected_messages": int(self.rejected_total()),
            "approach": cfg["learner"]["approach"],
            "clock": cfg["clock"],
            "done": self.done is not None,
            "events_missed": self.events_missed,
            "monitor_backlog": backlog,  # world events not aggregated yet (0: keeping up)
        }

    def summary(self, run: str, cfg: dict, out: str, monitor_rss: float) -> dict:
        """The run's final summary, from what the world's done and the learners' reports said."""
        d = self.done or {}
        st = self.status(run, cfg)
        with self._lock:
            reports = dict(self.reports)
        q = {aid: bytes.fromhex(r["q"]) for aid, r in reports.items()}
        agent_rss = [r["rss"] for r in reports.values()]
        return build_summary(
            run=run, approach=cfg["learner"]["approach"], agents=len(reports),
            obstacles=int(d.get("obs", st["obstacles"])), border_obstacles=int(d.get("border", 0)),
            ticks=int(d.get("t", self.metrics.last_tick + 1)), tick_rate=self.tick_rate,
            wall=float(d.get("wall", 0.0)), totals=self.metrics.totals(),
            deadline_misses=int(d.get("late", st["deadline_misses"])), processes=2 + len(reports),
            rss_mb={"world": d.get("rss"), "monitor": monitor_rss, "agent_max": max(agent_rss) if agent_rss else None},
            digest=run_digest(bytes.fromhex(d["digest"]), q) if d.get("digest") else None,
            transport="zenoh", clock=cfg["clock"], seed=cfg["world"]["seed"], out=out,
            lockstep_timeouts=int(d.get("miss", 0)), stale_actions=int(d.get("stale", st["stale_actions"])),
            latency_ms=d.get("latency_ms"), publish_ms=d.get("publish_ms"),
            rejected_messages=st["rejected_messages"], events_missed=self.events_missed,
            end=d.get("reason", "monitor stopped"))
