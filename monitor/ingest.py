"""The monitor's ingestion rules: which messages count, and how. Pure (no Zenoh), thread-safe.

The monitor process hands every message it receives to an ``Ingest``; the rules are here, with
unit tests of their own (docs/protocol.md, "What receivers refuse beyond the schema"):

- **events** come one tick at a time, in order. A new world epoch, once the world's token was
  seen to go, is a restarted world replaying from its checkpoint: ticks already counted are
  skipped (counted once); another epoch while the world runs is a forgery. A tick after
  a gap (a monitor that came up late, or was down, or a forgery) counts only once the next tick
  of the same epoch confirms it; then the ticks the monitor never saw are counted in
  ``events_missed``. A repeat within an epoch is rejected. So one forged ``events``, however well
  formed (a new epoch, a tick millions ahead), is never aggregated and cannot hold up the run.
- **reports** of an agent the monitor has not seen alive are held until its token appears (at
  most ``MAX_HELD``), then taken; a report older than the agent's last, or far ahead of the
  world, is rejected (a restarted learner's first report, with 0 steps, is taken).
- **done** counts only for this run's ticks: not for an earlier tick than the events it has.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from fleet.monitor.metrics import Metrics
from fleet.monitor.summary import build_summary, negotiation_figures, run_digest
from fleet.wire.errors import ProtocolError
from fleet.wire.messages import decode
from fleet.wire.ticks import MAX_TICK_JUMP, MAX_TICK_RATE, ends_this_run
from fleet.wire.tokens import Carriers

__all__ = [
    "DRAIN_MAX",
    "Ingest",
    "MAX_HELD",
    "NEW_EPOCH_SLACK",
]

log = logging.getLogger("fleet.monitor")

#: Most reports held for agents not (yet) seen alive.
MAX_HELD = 10_000
#: A restarted world's first tick may be this far past the last tick counted (the events of the
#: tick it checkpointed at may not have left before it died); further is a forgery.
NEW_EPOCH_SLACK = 2
#: Most events one drain aggregates before it returns (so a flood cannot hold up the loop's
#: flushes, status and the end of the run).
DRAIN_MAX = 10_000


class Ingest:
    def __init__(self, metrics: Metrics) -> None:
        self.metrics = metrics
        self.tick_rate = metrics.tick_rate
        self._lock = threading.Lock()  # reports and tokens may race: one lock for both
        self.last: dict = {}  # the latest events message taken ({}: none yet)
        self.epoch: int | None = None  # the world process's, from its events
        self.events_missed = 0  # world ticks this monitor never saw
        self._gap: dict | None = None  # a tick after a gap, waiting for the next one to confirm it
        self._replay: int | None = None  # the last tick a restarted world replayed
        self._resumed_at, self._down_for = time.monotonic(), 0.0
        self._world_gone = False  # the world's token ended since the epoch began
        self.rejected = 0
        self.mediator: dict | None = None  # a mediator's advice heard: {"advice": n, "told_to_wait": n}
        self.reports: dict[int, dict] = {}
        self.held: dict[int, dict] = {}  # reports of agents never seen alive
        self.held_by: dict[int, str | None] = {}  # the host that sent each held report (None: its own key)
        self.host_rej: dict[str, int] = {}  # each learner host's count of refused messages
        self.known: set[int] = set()  # every agent ever seen alive
        self.alive: set[int] = set()
        self.carriers = Carriers()  # who speaks for each agent (wire/tokens.py)
        self.done: dict | None = None

    def resumed(self, rejected: int, events_missed: int, down_for: float = 0.0) -> None:
        """Continue a monitor that died (its metrics were restored into ``self.metrics``);
        ``down_for``: seconds since its state was saved."""
        self.rejected, self.events_missed = rejected, events_missed
        self._resumed_at, self._down_for = time.monotonic(), max(0.0, down_for)
        if self.metrics.last_tick >= 0:
            self.last = {"t": self.metrics.last_tick}

    # ------------------------------------------------------------------ events
    def event(self, data: bytes) -> bool:
        """One ``events`` message; True if it was aggregated (with the one it confirmed)."""
        try:
            e = decode("events", data)
        except ProtocolError:
            self.rejected += 1
            return False
        t, ep, last = e["t"], e.get("e"), self.last
        if not last:
            return self._record(e) if t == 0 else self._confirm(e, 0)  # a late monitor's first tick
        lt = last["t"]
        if self.epoch is not None and ep == self.epoch:
            if t == lt + 1:
                return self._record(e)  # the next tick
            if t <= lt and self._replay is not None and t == self._replay + 1:
                self._replay = t  # a restarted world replaying: counted once
                return False
            self.rejected += 1  # the world's ticks come one by one:
            return False  # a repeat, a gap or a forgery
        if self.epoch is not None and not self._world_gone:
            self.rejected += 1  # another epoch while the world runs: a forgery
            return False
        if t <= lt:
            self.epoch, self._replay = ep, t  # a restarted world replays from its checkpoint
            self._world_gone = False
            return False
        if self.epoch is None:  # this monitor resumed: the world went on
            return self._confirm(e, lt + 1, self._gap_bound())
        if t <= lt + NEW_EPOCH_SLACK:  # a restarted world, just past what was counted
            self.events_missed += t - lt - 1
            self._world_gone = False
            return self._record(e)
        self.rejected += 1  # a new epoch never jumps ahead: a forgery
        return False

    def world_gone(self) -> None:
        """The world's liveliness token ended: the next epoch may be a restarted world's."""
        self._world_gone = True

    def _gap_bound(self) -> float:
        """How far ahead of its state a resumed monitor may find the world: as far as it could
        tick while the monitor was down."""
        down = time.monotonic() - self._resumed_at + self._down_for + 10.0
        return MAX_TICK_RATE * down

    def drain(self, q, block: float = 0.0, most: int = DRAIN_MAX) -> int:
        """Aggregate the ``events`` payloads queued in ``q`` (a queue.SimpleQueue): wait up to
        ``block`` seconds for the first, take at most ``most``; returns how many were taken."""

        n = 0
        while n < most:
            try:
                data = q.get(timeout=block) if (block and n == 0) else q.get_nowait()
            except queue.Empty:
                break
            self.event(data)
            n += 1
        return n

    def _confirm(self, e: dict, expected: int, most: float = MAX_TICK_JUMP) -> bool:
        """A tick after a gap (from ``expected`` on) counts only with the next tick of the same
        epoch after it, and only within ``most`` ticks: one forged tick, however well formed, is
        never aggregated."""
        if e["t"] - expected > most:
            self.rejected += 1
            return False
        g = self._gap
        if g is not None and g.get("e") == e.get("e") and e["t"] == g["t"] + 1:
            self._gap = None
            missed = g["t"] - expected
            self.events_missed += missed
            if expected == 0:
                log.warning("joined at tick %d: the figures miss ticks 0-%d", g["t"], g["t"] - 1)
            self._record(g)
            return self._record(e)
        if g is not None:
            self.rejected += 1  # the one it replaces was never confirmed
        self._gap = e
        return False

    def _record(self, e: dict) -> bool:
        m, t = self.metrics, e["t"]
        m.record_tick(
            t,
            e["dec"],
            e["col"],
            e["ent"],
            e["left"],
            e["mv"],
            e["step"],
            e["alive"],
            e.get("colo", ()),
            blocked=e.get("blk", ()),
            stuck=e.get("stk", ()),
            deadlocks=e.get("dl", 0),
            deadlocked=e.get("dlk", ()),
        )
        m.record_rewards(t, e["dec"], e["rw"])
        self.last, self.epoch, self._replay = e, e.get("e"), None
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
            self._report(aid, m)

    def host_report(self, host: str, data: bytes) -> list[tuple[int, dict]]:
        """Learner host ``host``'s ``hreport``: each entry is taken as that learner's ``report``,
        by the same rules, if the host speaks for it (one not seen alive yet is held until its
        token says which carrier does). The host's count of refused messages is counted once,
        not once per learner. Returns the entries as reports (for a recorder)."""
        try:
            m = decode("hreport", data)
        except ProtocolError:
            self.rejected += 1
            return []
        lost, q, steps, cov, ticks = set(m.get("lost", ())), m["q"], m["steps"], m["coverage"], m["t"]
        rss, final = m["rss"], m["final"]
        entries = []
        for k, aid in enumerate(m["ids"]):
            r = {
                "steps": steps[k],
                "q": q[32 * k : 32 * k + 32].hex(),
                "coverage": cov[k],
                "rss": rss,
                "final": final,
                "rej": 0,
                "t": ticks[k],
            }
            if aid in lost:
                r["lost"] = True
            entries.append((aid, r))
        with self._lock:
            owner = self.carriers.owner
            for aid, r in entries:
                if owner.get(aid, host) != host:
                    self.rejected += 1  # another carrier speaks for it
                else:
                    self._report(aid, r, host)
            if self.carriers.hosted_by(host):
                self.host_rej[host] = m["rej"]
        return entries

    def _report(self, aid: int, m: dict, host: str | None = None) -> None:
        """One report of agent ``aid`` (from ``host``, or on its own key), inside the lock."""
        before, held, last = self.reports.get(aid), self.held.get(aid), self.last
        if (last and m["t"] > last["t"] + 10 * self.tick_rate + 1000) or (
            held is not None and m["t"] < held["t"] and m["steps"] > 0
        ):
            self.rejected += 1  # ahead of the world by far, or older than the one held
        elif before is None and aid not in self.known:
            if aid in self.held or len(self.held) < MAX_HELD:
                self.held[aid] = m  # not (yet) a member: held until its token shows up
                self.held_by[aid] = host
            else:
                self.rejected += 1
        elif before is not None and (
            m["t"] - before["t"] > MAX_TICK_JUMP or (m["t"] < before["t"] and m["steps"] > 0)
        ):
            self.rejected += 1  # older than its last report, or absurdly ahead
        else:
            self.reports[aid] = m

    def token(self, aid: int, up: bool, host: str | None = None) -> None:
        """Agent ``aid``'s liveliness token (carried by ``host``, or its own) appeared (``up``) or
        disappeared, by the rules of ``fleet.wire.tokens``: a stranger's token for an agent that
        is alive changes nothing."""
        with self._lock:
            for aid, up, carrier in self.carriers.token(aid, host, up):
                if up:
                    self.alive.add(aid)
                    self.known.add(aid)
                    held, by = self.held.pop(aid, None), self.held_by.pop(aid, None)
                    if held is not None and aid not in self.reports:
                        if by is None or by == carrier:
                            self.reports[aid] = held
                        else:
                            self.rejected += 1  # a host's report for a learner another carrier has
                else:
                    self.alive.discard(aid)

    def finals_in(self, expected: set[int]) -> bool:
        """Whether every agent of ``expected`` has sent its final report."""
        return self.finals_missing(expected) == 0

    def finals_missing(self, expected: set[int]) -> int:
        """How many agents of ``expected`` have not sent their final report yet."""
        with self._lock:
            return len(expected - {aid for aid, r in self.reports.items() if r.get("final")})

    def members(self) -> set[int]:
        """The agents of the run: those that reported (a learner reports as soon as it starts; a
        bare token never does) and that the world stepped (a learner the world did not admit is
        none of the run's). The end of the run waits for their final reports."""
        with self._lock:
            return {aid for aid in self.reports if aid in self.metrics.agents}

    def stepped(self) -> set[int]:
        """The agents the world stepped (its events say): whose final reports the end of the run
        waits for, even if none came yet (a learner host reports its learners over a second, so
        a short run's learners may have sent nothing but their finals)."""
        with self._lock:
            return set(self.metrics.agents)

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
            learners = sum(r.get("rej", 0) for r in self.reports.values()) + sum(self.host_rej.values())
            held = len(self.held)
        return self.rejected + held + self.carriers.rejected + self.last.get("rej", 0) + learners

    # ------------------------------------------------------------------ figures
    def status(self, run: str, cfg: dict, backlog: int = 0) -> dict:
        """The ``status`` reply (docs/protocol.md): the run's figures so far."""
        t, last = self.metrics.total, self.last
        return {
            "run": run,
            "tick": int(self.metrics.last_tick + 1),
            "sim_seconds": round((self.metrics.last_tick + 1) / self.tick_rate, 3),
            "agents_alive": int(last.get("alive", len(self.alive))),  # the world's count, when it spoke
            "obstacles": int(last.get("obs", cfg["world"]["n_obstacles"])),
            "collisions": t.collisions,
            "collision_events": t.collision_events,
            "obstacle_collisions": t.obstacle_collisions,
            "agent_collisions": t.agent_collisions,
            "leaves": t.leaves,
            "distance": round(t.distance, 6),
            "collisions_per_distance": round(t.collisions_per_distance, 6),
            "contacts": t.contacts,
            "stuck_seconds": round(t.stuck_ticks / self.tick_rate, 3),
            "deadlocks": t.deadlocks,
            "deadlocked_seconds": round(t.deadlocked_ticks / self.tick_rate, 3),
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
        members = self.members()
        with self._lock:
            reports = {aid: r for aid, r in self.reports.items() if aid in members}
        q = {aid: bytes.fromhex(r["q"]) for aid, r in reports.items()}
        agent_rss = [r["rss"] for r in reports.values()]
        return build_summary(
            run=run,
            approach=cfg["learner"]["approach"],
            learner=cfg["learner"].get("learner", "sarsa"),
            agents=len(reports),
            obstacles=int(d.get("obs", st["obstacles"])),
            border_obstacles=int(d.get("border", 0)),
            ticks=int(d.get("t", self.metrics.last_tick + 1)),
            tick_rate=self.tick_rate,
            wall=float(d.get("wall", 0.0)),
            totals=self.metrics.totals(),
            deadline_misses=int(d.get("late", st["deadline_misses"])),
            processes=2 + len(reports),
            rss_mb={
                "world": d.get("rss"),
                "monitor": monitor_rss,
                "agent_max": max(agent_rss) if agent_rss else None,
            },
            digest=run_digest(bytes.fromhex(d["digest"]), q) if d.get("digest") else None,
            transport="zenoh",
            clock=cfg["clock"],
            seed=cfg["world"]["seed"],
            out=out,
            lockstep_timeouts=int(d.get("miss", 0)),
            stale_actions=int(d.get("stale", st["stale_actions"])),
            latency_ms=d.get("latency_ms"),
            publish_ms=d.get("publish_ms"),
            rejected_messages=st["rejected_messages"],
            events_missed=self.events_missed,
            checkpoints_lost=sorted(aid for aid, r in reports.items() if r.get("lost")),
            end=d.get("reason", "monitor stopped"),
            **self._negotiation(reports),
            **({"bags": d["bags"]} if d.get("bags") else {}),
            **({"mediator": dict(self.mediator)} if self.mediator else {}),
        )

    def advice(self, waits: int, steered: int = 0) -> None:
        """A mediator's advice was heard, telling ``waits`` agents to wait and steering ``steered``."""
        m = self.mediator = self.mediator or {"advice": 0, "told_to_wait": 0, "steered": 0}
        m["advice"] += 1
        m["told_to_wait"] += waits
        m["steered"] += steered

    def _negotiation(self, reports: dict) -> dict:
        """The learners' negotiation counts (their last reports), summed: {} without negotiation."""
        neg = [r["neg"] for r in reports.values() if r.get("neg")]
        if not neg:
            return {}
        sent, heard, yields = (sum(n[i] for n in neg) for i in range(3))
        return {
            "negotiation": negotiation_figures(
                sent, heard, yields, self.metrics.totals()["agent_seconds"] * self.tick_rate
            )
        }
