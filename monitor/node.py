"""The monitor process: aggregates the fleet's metrics, writes the run directory, answers status.

It subscribes to the world's per-tick ``events`` (with the learners' rewards, relayed by the
world), the agents' ``report``s and the world's ``done``; it serves ``status`` as a
queryable. Callbacks only enqueue or store; the main loop aggregates (monitor/metrics.py)
and appends completed seconds to series.csv. When the world is done it waits briefly for the
agents' final reports and writes summary.json, which ``fleet run`` prints.
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import queue
import sys
import threading
import time
from pathlib import Path

import zenoh
from fleet.monitor.metrics import Metrics
from fleet.monitor.rundir import RunDir
from fleet.monitor.summary import build_summary, run_digest
from fleet.wire.errors import ConfigError, FleetError, ProtocolError, Stopped
from fleet.wire.keys import Keys
from fleet.wire.messages import MAX_TICK_JUMP, decode, encode, ends_this_run
from fleet.wire.transport import fetch_config, make_config, open_session

from fleet.runtime import peak_rss_mb, quiet_gc, stop_on_signals, watch_parent

log = logging.getLogger("fleet.monitor")


class MonitorNode:
    def __init__(self, session: zenoh.Session, run: str, out: Path, stop: threading.Event,
                 report_wait: float = 3.0, config_timeout: float = 30.0, dashboard_port: int | None = None,
                 dashboard_host: str = "127.0.0.1", resume: bool = False) -> None:
        self.s = session
        self.keys = Keys(run)
        self.run_id = run
        self.stop = stop
        self.report_wait = report_wait
        self.cfg = fetch_config(session, self.keys, config_timeout, stop)
        self.tick_rate = float(self.cfg["world"]["tick_rate"])
        self.metrics = Metrics(self.tick_rate)
        self.out = RunDir(out)
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.reports: dict[int, dict] = {}
        self.alive: set[int] = set()
        self.done: dict | None = None
        self.done_event = threading.Event()
        self.rejected = 0
        self.strangers: dict[int, dict] = {}  # reports of agents never seen alive
        self.known: set[int] = set()  # every agent ever seen alive (a final report may follow its token's end)
        self._members = threading.Lock()
        self.last: dict = {}  # the latest events message's counters
        self.events_missed = 0  # world ticks whose events a restarted monitor never saw
        self._gap_ok = False
        self.epoch: int | None = None  # the world process's, from its events
        if resume:
            self._resume()
        self.status = self._status()
        # the dashboard's view: latest snapshot (bytes, decoded on demand), trails, charts
        self.dashboard_port = dashboard_port
        self.dashboard_host = dashboard_host
        self.dashboard = None
        self._snapshot: bytes | None = None
        self._frame_lock = threading.Lock()
        self._frame_tick = -1
        self._frame_snap: dict | None = None
        self.trails: dict[int, collections.deque] = {}
        self.qtables: dict[int, dict] = {}
        self.chart: collections.deque = collections.deque(maxlen=3000)
        self._chart_last = (time.monotonic(), 0)

    STATE = "monitor-state.json"

    def _resume(self) -> None:
        """Continue the run directory of a monitor that died: its aggregation from its last
        state file, series.csv cut back to the rows that state had written."""
        path = self.out.root / self.STATE
        if not path.exists():
            log.info("no %s in %s: starting afresh", self.STATE, self.out.root)
            return
        try:
            st = json.loads(path.read_text())
            if st.get("run") != self.run_id:
                raise ValueError(f"it is of run {st.get('run')!r}")
            metrics = Metrics.from_state(st["metrics"])
            self.out.resume_series(metrics._emitted)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ConfigError(f"cannot resume from {path}: {e}") from None
        self.metrics = metrics
        self.rejected = int(st.get("rejected", 0))
        self.events_missed = int(st.get("events_missed", 0))
        self.last = {"t": metrics.last_tick} if metrics.last_tick >= 0 else {}
        self._gap_ok = True
        log.info("resumed from %s at tick %d (%d series rows)", path, metrics.last_tick, metrics._emitted)

    def _save_state(self) -> None:
        self.out.write_json(self.STATE, {"run": self.run_id, "metrics": self.metrics.to_state(),
                                         "rejected": self.rejected, "events_missed": self.events_missed})

    # ------------------------------------------------------------------ callbacks
    def on_events(self, sample: zenoh.Sample) -> None:
        self.events.put(sample.payload.to_bytes())

    def on_report(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            m = decode("report", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        with self._members:
            before = self.reports.get(aid)
            held = self.strangers.get(aid)
            last = self.last  # the world's tick as the monitor knows it ({} before any events)
            if (last and m["t"] > last["t"] + 10 * self.tick_rate + 1000) or (
                    held is not None and m["t"] < held["t"] and m["steps"] > 0):
                self.rejected += 1  # ahead of the world by far, or older than the one held
            elif before is None and aid not in self.known:
                # not (yet) a member: held until its token shows up, counted as rejected if it never does
                if aid in self.strangers or len(self.strangers) < 10_000:
                    self.strangers[aid] = m
                else:
                    self.rejected += 1
            elif before is not None and (m["t"] - before["t"] > MAX_TICK_JUMP or (m["t"] < before["t"] and m["steps"] > 0)):
                # older than its last report, or absurdly ahead (a restarted learner's first report,
                # with 0 steps, is taken: it carries the table it resumed from)
                self.rejected += 1
            else:
                self.reports[aid] = m

    def on_alive(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
        except ProtocolError:
            self.rejected += 1
            return
        with self._members:  # one lock with on_report: a report and its token may race
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(aid)
                self.known.add(aid)
                held = self.strangers.pop(aid, None)
                if held is not None and aid not in self.reports:
                    self.reports[aid] = held
            else:
                self.alive.discard(aid)

    def on_done(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("done", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        last = self.last.get("t", -1) if self.last else -1  # (read without the drain's lock: a hint)
        if not ends_this_run(m["t"], last):
            self.rejected += 1  # the end of some other run
            return
        self.done = m
        self.done_event.set()

    def on_snapshot(self, sample: zenoh.Sample) -> None:
        self._snapshot = sample.payload.to_bytes()

    def on_status(self, query: zenoh.Query) -> None:
        query.reply(self.keys.status, encode("status", **self.status))

    # ------------------------------------------------------------------ aggregation
    def _drain(self, block: float = 0.0) -> int:
        n = 0
        m = self.metrics
        while True:
            try:
                data = self.events.get(timeout=block) if (block and n == 0) else self.events.get_nowait()
            except queue.Empty:
                return n
            try:
                e = decode("events", data)
            except ProtocolError:
                self.rejected += 1
                continue
            ep = e.get("e")
            if ep is not None and ep != self.epoch:
                if self.epoch is not None:
                    self._gap_ok = True  # a restarted world: it replays from its checkpoint
                self.epoch = ep
            if self._gap_ok and self.last and e["t"] <= self.last["t"] and self.last["t"] - e["t"] <= MAX_TICK_JUMP:
                continue  # ticks the monitor already counted (a world replaying them): counted once
            if self._gap_ok and self.last and 0 < e["t"] - self.last["t"] <= MAX_TICK_JUMP:
                self.events_missed += e["t"] - self.last["t"] - 1  # resumed: the ticks it was down for
                self._gap_ok = False
            elif self.last and not (e["t"] == self.last["t"] + 1 or self.last["t"] - e["t"] > MAX_TICK_JUMP):
                self.rejected += 1  # the world's ticks come one by one: a repeat, a gap or a forgery
                continue
            if not self.last and 0 < e["t"] <= MAX_TICK_JUMP:
                # the first tick this monitor sees is not the run's first: it came up late
                self.events_missed += e["t"]
                log.warning("joined at tick %d: the figures miss ticks 0-%d", e["t"], e["t"] - 1)
            m.record_tick(e["t"], e["dec"], e["col"], e["ent"], e["left"], e["mv"], e["step"], e["alive"])
            rw = e["rw"]
            if len(rw) == len(e["dec"]):
                m.record_rewards(e["t"], e["dec"], rw)
            self.last = e
            n += 1

    def _status(self) -> dict:
        t = self.metrics.total
        last = self.last
        rejected = self.rejected + len(self.strangers) + last.get("rej", 0) + sum(r.get("rej", 0) for r in self.reports.values())
        return {
            "run": self.run_id,
            "tick": int(self.metrics.last_tick + 1),
            "sim_seconds": round((self.metrics.last_tick + 1) / self.tick_rate, 3),
            "agents_alive": len(self.alive),
            "obstacles": int(last.get("obs", self.cfg["world"]["n_obstacles"])),
            "collisions": t.collisions,
            "collision_events": t.collision_events,
            "leaves": t.leaves,
            "distance": round(t.distance, 6),
            "collisions_per_distance": round(t.collisions_per_distance, 6),
            "deadline_misses": int(last.get("late", 0)),
            "lockstep_timeouts": int(last.get("miss", 0)),
            "stale_actions": int(last.get("stale", 0)),
            "rejected_messages": int(rejected),
            "approach": self.cfg["learner"]["approach"],
            "clock": self.cfg["clock"],
            "done": self.done is not None,
            "events_missed": self.events_missed,
            "monitor_backlog": self.events.qsize(),  # world events not aggregated yet (0: keeping up)
        }

    # ------------------------------------------------------------------ dashboard
    def frame(self) -> dict:
        """What the dashboard shows now (called from the dashboard's thread)."""
        with self._frame_lock:
            data = self._snapshot
            if data is not None:
                try:
                    snap = decode("snapshot", data)
                    if snap["tick"] != self._frame_tick:
                        ids = [int(a) for a in snap["agents"]["id"]]
                        xys = [(float(x), float(y)) for x, y in snap["agents"]["xy"]]
                        self._frame_tick = snap["tick"]
                        self._frame_snap = snap
                        for aid, xy in zip(ids, xys):
                            self.trails.setdefault(aid, collections.deque(maxlen=40)).append(xy)
                        for gone in set(self.trails) - set(ids):
                            del self.trails[gone]
                except (ProtocolError, KeyError, TypeError, ValueError):
                    self.rejected += 1  # a malformed snapshot: counted once, then forgotten
                    self._snapshot = None
            snap = self._frame_snap
            st = dict(self.status)
            chart = list(self.chart)
        reports = {str(a): {"coverage": r["coverage"], "rss": r["rss"], "steps": r["steps"]}
                   for a, r in list(self.reports.items())}
        f = {"status": st, "chart": chart, "reports": reports, "alive": sorted(self.alive),
             "approach": self.cfg["learner"]["approach"],
             "states": 16 if self.cfg["learner"]["approach"] == "cardinal" else
             int(self.cfg["learner"].get("angle_bins", 25)) * int(self.cfg["learner"].get("distance_bins", 20))}
        if snap is not None:
            obs = snap["obstacles"]
            f["world"] = {"tick": snap["tick"], "size": snap["size"], "agents": snap["agents"],
                          "paused": bool(snap.get("paused"))}
            f["trails"] = {str(a): list(t) for a, t in self.trails.items()}
            f["obstacles"] = obs
            f["obstacles_version"] = [len(obs["id"]), obs["id"][-1] if obs["id"] else -1, *snap["size"]]
        return f

    def _chart_point(self) -> None:
        st = self.status
        now = time.monotonic()
        t_prev, tick_prev = self._chart_last
        rate = (st["tick"] - tick_prev) / (now - t_prev) if now > t_prev else 0.0
        self._chart_last = (now, st["tick"])
        with self._frame_lock:
            self.chart.append([st["sim_seconds"], st["collisions"], st["leaves"], st["collisions_per_distance"],
                               round(rate, 1), st["deadline_misses"]])

    def send_command(self, fields: dict) -> dict:
        from fleet.wire.transport import send_command

        try:
            r = send_command(self.s, self.keys, **fields)
        except Exception as e:  # noqa: BLE001 - any failure becomes a refused reply for the page
            return {"ok": False, "error": str(e)}
        return {k: v for k, v in r.items() if k not in ("v", "k")}

    def on_qtable(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
            m = decode("qtable", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        self.qtables[aid] = {"approach": m["approach"], "states": m["states"], "q": m["q"], "visits": m["visits"]}

    def get_qtable(self, aid: int) -> dict | None:
        """Ask the agent for a fresh table and return the latest one it sent (up to 2 s)."""
        before = self.qtables.get(aid)
        self._q_req.put(self.keys.qtable_request(aid), b"")
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            got = self.qtables.get(aid)
            if got is not None and got is not before:
                return got
            time.sleep(0.05)
        return self.qtables.get(aid)

    def summary(self) -> dict:
        d = self.done or {}
        cfg = self.cfg
        totals = self.metrics.totals()
        ticks = int(d.get("t", self.metrics.last_tick + 1))
        q = {aid: bytes.fromhex(r["q"]) for aid, r in self.reports.items()}
        agent_rss = [r["rss"] for r in self.reports.values()]
        st = self._status()
        return build_summary(
            run=self.run_id, approach=cfg["learner"]["approach"], agents=len(self.reports),
            obstacles=int(d.get("obs", st["obstacles"])), border_obstacles=int(d.get("border", 0)), ticks=ticks,
            tick_rate=self.tick_rate, wall=float(d.get("wall", 0.0)), totals=totals,
            deadline_misses=int(d.get("late", st["deadline_misses"])), processes=2 + len(self.reports),
            rss_mb={"world": d.get("rss"), "monitor": peak_rss_mb(),
                    "agent_max": max(agent_rss) if agent_rss else None},
            digest=run_digest(bytes.fromhex(d["digest"]), q) if d.get("digest") else None,
            transport="zenoh", clock=cfg["clock"], seed=cfg["world"]["seed"], out=str(self.out.root),
            lockstep_timeouts=int(d.get("miss", 0)),
            stale_actions=int(d.get("stale", st["stale_actions"])),
            latency_ms=d.get("latency_ms"),
            publish_ms=d.get("publish_ms"),
            rejected_messages=st["rejected_messages"],
            events_missed=self.events_missed,
            end=d.get("reason", "monitor stopped"),
        )

    def run(self) -> dict:
        s, k = self.s, self.keys
        subs = [
            s.declare_subscriber(k.events, self.on_events),
            s.declare_subscriber(k.report_all, self.on_report),
            s.declare_subscriber(k.done, self.on_done),
            s.liveliness().declare_subscriber(k.alive_agent_all, self.on_alive, history=True),
        ]
        if self.dashboard_port is not None:
            from fleet.monitor.dashboard import Dashboard

            subs.append(s.declare_subscriber(k.snapshot, self.on_snapshot))
            subs.append(s.declare_subscriber(k.qtable_all, self.on_qtable))
            self._q_req = s
            self.dashboard = Dashboard(self.frame, self.send_command, self.get_qtable,
                                       host=self.dashboard_host, port=self.dashboard_port)
            url = self.dashboard.start()
            log.info("dashboard at %s", url)
        status_q = s.declare_queryable(k.status, self.on_status)
        token = s.liveliness().declare_token(k.alive_monitor)
        quiet_gc()
        try:
            last_flush = time.monotonic()
            while not self.stop.is_set() and not self.done_event.is_set():
                self._drain(block=0.2)
                now = time.monotonic()
                if now - last_flush >= 0.5:
                    self.out.append_series(self.metrics.rows())
                    self._save_state()  # after the rows: a restart cuts series.csv back to this state
                    self.status = self._status()
                    self._chart_point()
                    last_flush = now
            if not self.done_event.is_set():
                # asked to stop: the world is likely stopping too; give its done a moment
                t_end = time.monotonic() + min(1.5, self.report_wait)
                while not self.done_event.is_set() and time.monotonic() < t_end:
                    self._drain(block=0.05)
            # the end: take every event the world sent, then wait for the final reports
            expected = set(self.alive) | set(self.reports)
            # (no done: the world is gone or never ran, so the learners may never hear the end)
            t_end = time.monotonic() + (self.report_wait if self.done_event.is_set() else 1.5)
            while time.monotonic() < t_end:
                self._drain(block=0.05)
                finals = {aid for aid, r in self.reports.items() if r.get("final")}
                if expected <= finals and self.events.empty():
                    break
            self._drain()
            self.out.append_series(self.metrics.rows(final=True))
            self.out.close()
            self.status = self._status()
            summary = self.summary()
            self.out.write_agents(self.metrics)
            self.out.write_json("summary.json", summary)
            (self.out.root / self.STATE).unlink(missing_ok=True)  # finished: nothing to resume
            return summary
        finally:
            if self.dashboard is not None:
                self.dashboard.stop()
            token.undeclare()
            status_q.undeclare()
            for sub in subs:
                sub.undeclare()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="fleet monitor", description="Aggregate a fleet's metrics.")
    p.add_argument("--connect", action="append", default=[])
    p.add_argument("--run", required=True)
    p.add_argument("--out", default=None, help="run directory (default runs/<run>)")
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--connect-timeout", type=float, default=10.0)
    p.add_argument("--dashboard-port", type=int, default=None, help="serve the dashboard on this port (0: any)")
    p.add_argument("--dashboard-host", default="127.0.0.1")
    p.add_argument("--resume", action="store_true", help="continue the run directory of a monitor that died")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")
    stop = stop_on_signals()
    watch_parent(stop)
    try:
        conf = make_config("client", connect=a.connect, config_file=a.zenoh_config, connect_timeout=a.connect_timeout)
        with open_session(conf) as session:
            MonitorNode(session, a.run, Path(a.out or f"runs/{a.run}"), stop,
                        dashboard_port=a.dashboard_port, dashboard_host=a.dashboard_host, resume=a.resume).run()
    except Stopped:
        return 0
    except FleetError as e:
        sys.stderr.write(f"fleet monitor: error: {e}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
