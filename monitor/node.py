"""The monitor process: aggregates the fleet's metrics, writes the run directory, answers
status, serves the dashboard. Wiring only.

The rules of what counts live in ``monitor/ingest.py`` (events in order, held reports, the
end of the run), the figures in ``monitor/metrics.py``, what the dashboard shows in
``monitor/view.py``; each has tests of its own. This module subscribes, hands every message
over, and runs the loop: aggregate the queued events, append complete seconds to series.csv,
save its state for a restart, and at the world's done wait briefly for the final reports and
write summary.json, which ``fleet run`` prints.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import secrets
import sys
import threading
import time
from pathlib import Path

import zenoh

from fleet.monitor.ingest import Ingest
from fleet.monitor.metrics import Metrics
from fleet.monitor.options import OPTIONS
from fleet.monitor.rundir import RunDir
from fleet.monitor.view import DashboardView, Watch
from fleet.options import parser
from fleet.runtime import peak_rss_mb, quiet_gc, stop_on_signals, watch_parent
from fleet.wire.errors import ConfigError, FleetError, ProtocolError, Stopped
from fleet.wire.keys import Keys
from fleet.wire.learner_config import n_states_of
from fleet.wire.messages import MAX_EVENTS_BYTES, decode, encode
from fleet.wire.transport import fetch_config, make_config, open_session, send_command

__all__ = [
    "FINALS_CAP_S",
    "FLUSH_S",
    "STATE",
    "MonitorNode",
    "lower_thread_priority",
    "main",
    "run",
]

log = logging.getLogger("fleet.monitor")

STATE = "monitor-state.json"
#: Seconds between flushes of series.csv and the monitor's state (and chart points).
FLUSH_S = 0.5


#: Longest the end of a run waits for final reports that keep arriving (seconds).
FINALS_CAP_S = 120.0


class MonitorNode:
    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        out: Path,
        stop: threading.Event,
        report_wait: float = 3.0,
        config_timeout: float = 30.0,
        dashboard_port: int | None = None,
        dashboard_host: str = "127.0.0.1",
        resume: bool = False,
        dashboard_token: str | None = None,
        read_only: bool = False,
        record: bool = False,
        nice: int = 0,
    ) -> None:
        self.s, self.keys, self.run_id, self.stop = session, Keys(run), run, stop
        self.nice = nice
        self.report_wait = report_wait
        self.cfg = fetch_config(session, self.keys, config_timeout, stop)
        self.ingest = Ingest(Metrics(float(self.cfg["world"]["tick_rate"])))
        self.n_agents = int(self.cfg["world"].get("n_agents", 0))  # (ids 0..n-1: the world's own)
        self.out = RunDir(out)
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.done_event = threading.Event()
        if resume:
            self._resume()
        lc = self.cfg["learner"]
        states = n_states_of(lc)
        self.view = DashboardView(
            lc["approach"], states
        )  # (its count of malformed snapshots is in the status)
        self.dashboard_port, self.dashboard_host = dashboard_port, dashboard_host
        self.dashboard_token, self.read_only = dashboard_token, read_only
        self.dashboard = None  # (its count of malformed page messages is in the status too)
        self.watch, self._snap_sub = (
            None,
            None,
        )  # (with a dashboard: whether a page watches; the snapshots' subscriber)
        self.recorder = None
        if record:
            from fleet.recording import next_segment  # lazy: only when this feature is on
            from fleet.recording.recorder import Recorder  # lazy: only when this feature is on

            self.recorder = Recorder(next_segment(self.out.root), run, float(self.cfg["world"]["tick_rate"]))
            self.recorder.put(
                "world/config",
                encode("config", **{k: v for k, v in self.cfg.items() if k not in ("v", "k")}),
                tick=0,
            )
            log.info("recording to %s", self.recorder.path)
        self.status = self._status()

    # ------------------------------------------------------------------ state for a restart
    def _resume(self) -> None:
        """Continue the run directory of a monitor that died: its aggregation from its last
        state file, series.csv cut back to the rows that state had written."""
        path = self.out.root / STATE
        if not path.exists():
            log.info("no %s in %s: starting afresh", STATE, self.out.root)
            return
        try:
            st = json.loads(path.read_text())
            if st.get("run") != self.run_id:
                raise ValueError(f"it is of run {st.get('run')!r}")
            metrics = Metrics.from_state(st["metrics"])
            self.out.resume_series(metrics._emitted)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ConfigError(f"cannot resume from {path}: {e}") from None
        self.ingest = Ingest(metrics)
        self.ingest.resumed(
            int(st.get("rejected", 0)),
            int(st.get("events_missed", 0)),
            down_for=time.time() - path.stat().st_mtime,
        )
        log.info("resumed from %s at tick %d (%d series rows)", path, metrics.last_tick, metrics._emitted)

    def _save_state(self) -> None:
        i = self.ingest
        self.out.write_json(
            STATE,
            {
                "run": self.run_id,
                "metrics": i.metrics.to_state(),
                "rejected": i.rejected,
                "events_missed": i.events_missed,
            },
            indent=None,
        )

    def _status(self) -> dict:
        st = self.ingest.status(self.run_id, self.cfg, self.events.qsize())
        st["rejected_messages"] += self.view.rejected + (self.dashboard.bad_messages if self.dashboard else 0)
        if self.recorder is not None:
            st["rejected_messages"] += self.recorder.rejected
        return st

    # ------------------------------------------------------------------ callbacks
    def _agent(self, sample: zenoh.Sample) -> int | None:
        try:
            return self.keys.agent_id_of(sample.key_expr)
        except ProtocolError:
            self.ingest.rejected += 1
            return None

    def on_report(self, sample: zenoh.Sample) -> None:
        aid = self._agent(sample)
        if aid is not None:
            data = sample.payload.to_bytes()
            self.ingest.report(aid, data)
            if self.recorder is not None and self._ours(aid):
                self.recorder.put(f"agent/{aid}/report", data)

    def on_host_report(self, sample: zenoh.Sample) -> None:
        try:
            host = self.keys.host_of(sample.key_expr)
        except ProtocolError:
            host = None
        if host is None:
            self.ingest.rejected += 1
            return
        entries = self.ingest.host_report(host, sample.payload.to_bytes())
        if self.recorder is not None:  # (a recording keeps one report per learner: docs/formats.md)
            for aid, r in entries:
                self.recorder.put(f"agent/{aid}/report", encode("report", **r))

    def on_events(self, sample: zenoh.Sample) -> None:
        if len(sample.payload) > MAX_EVENTS_BYTES:  # no world sends that much: not even copied
            self.ingest.rejected += 1
            return
        data = sample.payload.to_bytes()
        self.events.put(data)
        if self.recorder is not None:
            self.recorder.put("world/events", data)

    def on_record(self, sample: zenoh.Sample) -> None:
        """Snapshots, checkpoints and the world's command log: for the recording only (the
        checkpoints of the run's agents only)."""
        topic = self.keys.topic(sample.key_expr)
        if topic.startswith("agent/"):
            aid = self._agent(sample)
            if aid is None or not self._ours(aid):
                self.recorder.rejected += 1
                return
        self.recorder.put(topic, sample.payload.to_bytes())

    def _ours(self, aid: int) -> bool:
        """Whether ``aid`` is one of the run's agents (the world's ids, or one seen alive): a
        recording keeps no made-up agent's messages."""
        return aid < self.n_agents or aid in self.ingest.known

    def on_alive(self, sample: zenoh.Sample) -> None:
        try:
            aid, host = self.keys.agent_id_of(sample.key_expr), self.keys.host_of(sample.key_expr)
        except ProtocolError:
            self.ingest.rejected += 1
            return
        self.ingest.token(aid, sample.kind == zenoh.SampleKind.PUT, host)

    def on_done(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        if self.recorder is not None:
            self.recorder.put("world/done", data)
        if self.ingest.done_message(data):
            self.done_event.set()

    def on_qtable(self, sample: zenoh.Sample) -> None:
        aid = self._agent(sample)
        if aid is not None:
            self.view.qtable(aid, sample.payload.to_bytes(), known=aid in self.ingest.known)

    # ------------------------------------------------------------------ the dashboard's callables
    def frame(self) -> dict:
        self.watch.seen()
        return self.view.frame(self.status, dict(self.ingest.reports), set(self.ingest.alive))

    def _follow_watch(self) -> None:
        """Take the world's snapshots only while a page watches (``Watch``): declared again at
        the first frame asked for, within one pass of the loop; the page shows the last one
        meanwhile."""
        watched = self.watch.watched()
        if watched and self._snap_sub is None:
            self._snap_sub = self.s.declare_subscriber(
                self.keys.snapshot, lambda sample: self.view.snapshot(sample.payload.to_bytes())
            )
        elif not watched and self._snap_sub is not None:
            self._snap_sub.undeclare()
            self._snap_sub = None

    def command(self, fields: dict) -> dict:
        try:
            r = send_command(self.s, self.keys, **fields)
        except Exception as e:  # any failure becomes a refused reply for the page
            return {"ok": False, "error": str(e)}
        return {k: v for k, v in r.items() if k not in ("v", "k")}

    def get_qtable(self, aid: int) -> dict | None:
        """Ask the agent for a fresh table and return the latest one it sent (up to 2 s)."""
        before = self.view.qtables.get(aid)
        self.s.put(self.keys.qtable_request(aid), b"")
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            got = self.view.qtables.get(aid)
            if got is not None and got is not before:
                return got
            time.sleep(0.05)
        return self.view.qtables.get(aid)

    # ------------------------------------------------------------------ the loop
    def on_advice(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("advice", sample.payload.to_bytes())
        except ProtocolError:
            self.ingest.rejected += 1
            return
        self.ingest.advice(len(m["wait"]), len(m.get("to", ())))

    def _drain(self, block: float = 0.0) -> int:
        return self.ingest.drain(self.events, block)

    def run(self) -> dict:
        s, k = self.s, self.keys
        subs = [
            s.declare_subscriber(k.events, self.on_events),
            s.declare_subscriber(k.report_all, self.on_report),
            s.declare_subscriber(k.done, self.on_done),
            s.declare_subscriber(k.host_report_all, self.on_host_report),
            s.liveliness().declare_subscriber(k.alive_agent_all, self.on_alive, history=True),
            s.liveliness().declare_subscriber(
                k.alive_world,
                lambda smp: smp.kind == zenoh.SampleKind.DELETE and self.ingest.world_gone(),
                history=True,
            ),
        ]
        if self.recorder is not None:
            subs += [
                s.declare_subscriber(key, self.on_record) for key in (k.snapshot, k.checkpoint_all, k.cmdlog)
            ]
        if self.cfg["learner"].get("mediated"):  # count what a mediator said, for the summary
            subs.append(s.declare_subscriber(k.advice, self.on_advice))
        if self.dashboard_port is not None:
            from fleet.monitor.dashboard import Dashboard  # lazy: only when this feature is on

            self.watch = Watch()
            self._follow_watch()  # (watched at first: the snapshots from the start)
            subs.append(s.declare_subscriber(k.qtable_all, self.on_qtable))
            given = self.dashboard_token or os.environ.get("FLEET_DASHBOARD_TOKEN")
            token = given or (None if self.read_only else secrets.token_urlsafe(18))
            self.dashboard = Dashboard(
                self.frame,
                self.command,
                self.get_qtable,
                host=self.dashboard_host,
                port=self.dashboard_port,
                token=token,
                read_only=self.read_only,
            )
            url = self.dashboard.start()
            # a token it was given (fleet run's, which prints it) stays out of its log; its own is shown
            log.info("dashboard at %s", url.replace(token, "...") if given else url)
        subs.append(
            s.declare_queryable(k.status, lambda q: q.reply(k.status, encode("status", **self.status)))
        )
        subs.append(s.liveliness().declare_token(k.alive_monitor))
        if self.nice:
            lower_thread_priority(self.nice)
        quiet_gc()
        try:
            last_flush = time.monotonic()
            while not self.stop.is_set() and not self.done_event.is_set():
                self._drain(block=0.2)
                if self.dashboard is not None:
                    self._follow_watch()
                if time.monotonic() - last_flush >= FLUSH_S:
                    self.out.append_series(self.ingest.metrics.rows())
                    self._save_state()  # after the rows: a restart cuts series.csv back to this state
                    self.status = self._status()
                    self.view.chart_point(self.status)
                    last_flush = time.monotonic()
            return self._finish()
        finally:
            if self.dashboard is not None:
                self.dashboard.stop()
            if self._snap_sub is not None:
                self._snap_sub.undeclare()
            for sub in subs:
                sub.undeclare()
            if self.recorder is not None:
                self.recorder.close()  # (a no-op after _finish closed it with the summary)

    def _finish(self) -> dict:
        """The end: every event the world sent, the final reports, then the files."""
        if not self.done_event.is_set():
            # asked to stop: the world is likely stopping too; give its done a moment
            t_end = time.monotonic() + min(1.5, self.report_wait)
            while not self.done_event.is_set() and time.monotonic() < t_end:
                self._drain(block=0.05)
        expected = self.ingest.stepped()  # (every member is among them)
        # (no done: the world is gone or never ran, so the learners may never hear the end)
        # the final reports: up to report_wait, and longer while they keep coming (a host of
        # thousands of learners sends its finals one by one), up to FINALS_CAP_S in all
        wait = self.report_wait if self.done_event.is_set() else 1.5
        t0 = time.monotonic()
        t_end, missing = t0 + wait, None
        while time.monotonic() < t_end:
            self._drain(block=0.05)
            now_missing = self.ingest.finals_missing(expected)
            if now_missing == 0 and self.events.empty():
                break
            if missing is not None and now_missing < missing:
                t_end = min(t0 + FINALS_CAP_S, max(t_end, time.monotonic() + wait))
            missing = now_missing
        self._drain()
        metrics = self.ingest.metrics
        self.out.append_series(metrics.rows(final=True))
        self.out.close()
        self.status = self._status()
        summary = self.ingest.summary(self.run_id, self.cfg, str(self.out.root), peak_rss_mb())
        summary["rejected_messages"] = self.status["rejected_messages"]
        if self.recorder is not None:
            try:
                summary["recording"] = self.recorder.close(summary)
            except (
                Exception
            ) as e:  # (Recorder.close reports its own; anything else must not cost the summary)
                summary["recording"] = {"error": f"{type(e).__name__}: {e}"}
        self.out.write_agents(metrics)
        self.out.write_json("summary.json", summary)
        (self.out.root / STATE).unlink(missing_ok=True)  # finished: nothing to resume
        return summary


def lower_thread_priority(nice: int) -> None:
    """Lower the calling thread's CPU priority by ``nice`` (Linux: niceness is per thread, and
    threads started earlier keep theirs), else the whole process's. The monitor's main thread
    decodes and aggregates; its Zenoh threads, started before, keep receiving at the others'
    priority, so the world's events (sent with BLOCK) never wait on a monitor put behind."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), os.getpriority(os.PRIO_PROCESS, 0) + nice)
    except (AttributeError, OSError):
        os.nice(nice)


def main(argv: list[str] | None = None) -> int:
    """`python -m fleet.monitor.node --run R --connect ... [--dashboard --port P]` (monitor/options.py)."""

    a = parser("fleet monitor", "Aggregate a fleet's metrics.", OPTIONS).parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")
    stop = stop_on_signals()
    watch_parent(stop)
    try:
        run(a, stop)
    except Stopped:
        return 0
    except FleetError as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        return 2
    return 0


def run(a, stop: threading.Event) -> dict:
    """Open the monitor's session (a client) and run it, options ``a`` as parsed from OPTIONS."""

    nice = getattr(a, "nice", 0)
    if not 0 <= nice <= 19:
        raise ConfigError(f"--nice must be in 0-19, got {nice}")
    conf = make_config(
        "client", connect=a.connect, config_file=a.zenoh_config, connect_timeout=a.connect_timeout
    )
    with open_session(conf) as session:
        return MonitorNode(
            session,
            a.run,
            Path(a.out or f"runs/{a.run}"),
            stop,
            dashboard_port=a.port if a.dashboard else None,
            dashboard_host=a.host,
            resume=a.resume,
            dashboard_token=a.dashboard_token,
            read_only=a.read_only,
            record=a.record,
            nice=nice,
        ).run()


if __name__ == "__main__":
    raise SystemExit(main())
