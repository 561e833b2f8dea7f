"""The agent process: one learner, one onboard computer (zenoh client).

Lean by design: stdlib, msgpack, zenoh and the pure learner; no numpy, no typer (the
paper's whole simulator ran in under 30 MB). It asks the world for its configuration,
resumes from its Q-table checkpoint when one exists, and then answers each ``sense``
message of its key with an ``act`` on its own key, inside the subscriber's callback (one
decode, one SARSA step, one put). The main thread checkpoints the Q-table atomically
every ``checkpoint_every`` steps and at exit, and reports to the monitor.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import zenoh
from fleet.agent.encoders import Motion
from fleet.agent.learner import SarsaLearner, agent_rng
from fleet.agent.qtable import QTable
from fleet.wire.errors import ConfigError, FleetError, ProtocolError, Stopped
from fleet.wire.keys import Keys
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.messages import decode, encode, ends_this_run, fresh_tick
from fleet.wire.transport import fetch_config, make_config, open_session

from fleet.runtime import peak_rss_mb, quiet_gc, stop_on_signals, watch_parent


def say(msg: str) -> None:
    """One log line on stderr (the logging module costs the lean process ~1 MiB)."""
    sys.stderr.write(f"{time.strftime('%H:%M:%S')} fleet.agent {msg}\n")
    sys.stderr.flush()


#: Seconds between reports to the monitor (coverage, RSS, Q digest); checkpoints go to disk
#: every ``checkpoint_every`` steps.
REPORT_EVERY_S = 1.0


def build_learner(cfg: dict, agent_id: int, overrides: dict | None = None):
    """(LearnerConfig, SarsaLearner, checkpoint_every) for one agent from the world's config."""
    w = cfg["world"]
    lconf = LearnerConfig(**{**cfg["learner"], **(overrides or {})})
    learner = SarsaLearner(lconf, Motion(float(w["speed"]), float(w["turn_deg"])),
                           agent_rng(int(w["seed"]), agent_id), float(w["sensor_range"]))
    return lconf, learner, int(cfg.get("checkpoint_every") or 1250)


def start_from(learner: SarsaLearner, checkpoint: Path, resume: bool, initial: Path | None, agent_id: int) -> None:
    """Resume from the agent's own checkpoint (a restarted onboard computer), else start from an
    initial table when one is given, else from zeros (Algorithm 4, line 1)."""
    source = checkpoint if resume and checkpoint.exists() else initial
    if source is not None and source.exists():
        q, meta = QTable.load(source, learner.config.approach, learner.encoder.n_states)
        learner.q = q
        say(f"agent {agent_id} loaded {source} (tick {meta.get('tick')})")


def ends_our_run(sample: zenoh.Sample, last_tick: int) -> bool:
    """Whether a sample on the ``done`` key ends the run of a learner at ``last_tick``."""
    try:
        m = decode("done", sample.payload.to_bytes())
    except ProtocolError:
        return False
    return ends_this_run(m["t"], last_tick)


def learner_args(p: argparse.ArgumentParser, what: str) -> None:
    """The options an agent process and a learner host share (``what``: whose checkpoints)."""
    p.add_argument("--connect", action="append", default=[], help="zenoh endpoint of the world (router)")
    p.add_argument("--run", required=True, help="the run's id")
    p.add_argument("--checkpoint-dir", default=".", help=f"where {what} kept")
    p.add_argument("--no-resume", action="store_true", help="do not resume from the checkpoint: start afresh")
    p.add_argument("--initial", default=None, help="a directory of agent-<id>.qtable to start from")
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--connect-timeout", type=float, default=10.0)
    p.add_argument("--config-timeout", type=float, default=30.0, help="seconds to wait for the world's configuration")


def learner_main(p: argparse.ArgumentParser, argv: list[str] | None, body) -> int:
    """Parse, stop on signals (or when `fleet run` is gone), and run ``body(args, stop, open)``,
    where ``open()`` opens the client session: exit 0, or 2 with one line on bad input."""
    try:
        a = p.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    stop = stop_on_signals()
    watch_parent(stop)

    def open_client():
        if not a.connect and a.zenoh_config is None:
            raise ConfigError("give --connect ENDPOINT (or --zenoh-config FILE)")
        return open_session(make_config("client", connect=a.connect, config_file=a.zenoh_config,
                                        connect_timeout=a.connect_timeout))

    try:
        body(a, stop, open_client)
    except Stopped:
        return 0
    except FleetError as e:
        sys.stderr.write(f"fleet agent: error: {e}\n")
        return 2
    return 0


class AgentNode:
    def __init__(self, session: zenoh.Session, run: str, agent_id: int, checkpoint: Path,
                 stop: threading.Event, overrides: dict | None = None, config_timeout: float = 30.0,
                 resume: bool = True, initial: Path | None = None) -> None:
        self.s = session
        self.keys = Keys(run)
        self.id = agent_id
        self.stop = stop
        self.checkpoint = checkpoint
        cfg = fetch_config(session, self.keys, config_timeout, stop)
        self.learner_config, self.learner, self.checkpoint_every = build_learner(cfg, agent_id, overrides)
        start_from(self.learner, checkpoint, resume, initial, agent_id)
        self.last_tick = -1
        self.epoch: int | None = None  # the world's, from its tick messages
        self.rejected = 0

    def on_sense(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("sense", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        t = m["t"]
        e = m.get("e")
        if e is not None and e != self.epoch:
            if self.epoch is not None:
                self.last_tick = -1  # a new world process (restarted): its ticks start afresh
            self.epoch = e
        if not fresh_tick(t, self.last_tick):
            self.rejected += 1  # a stale, repeated or absurdly future tick
            return
        self.last_tick = t
        dec = self.learner.step(m["b"], m["d"])
        self.act_pub.put(encode("act", t=t, a=dec.action, r=dec.reward, s=dec.state))

    def on_done(self, sample: zenoh.Sample) -> None:
        """The world's end of the run: stop (a malformed or foreign one is counted, not obeyed)."""
        if ends_our_run(sample, self.last_tick):
            self.stop.set()
        else:
            self.rejected += 1

    def publish_qtable(self) -> None:
        q = self.snapshot()
        data = encode("qtable", approach=self.learner_config.approach, states=q.n_states, q=q.q, visits=q.visits)
        self.q_pub.put(data)

    def snapshot(self) -> QTable:
        """A consistent copy of the table (each list copy is atomic under the GIL)."""
        return QTable(self.learner.q.n_states, self.learner.q.q[:], self.learner.q.visits[:])

    def save(self, q: QTable) -> None:
        q.save(self.checkpoint, self.learner_config.approach, {"agent": self.id, "tick": self.last_tick})

    def report(self, q: QTable, final: bool) -> None:
        self.report_pub.put(encode(
            "report", steps=self.learner.steps, q=q.digest().hex(),
            coverage=q.coverage(), rss=peak_rss_mb(), final=final, rej=self.rejected, t=max(0, self.last_tick)))

    def run(self) -> None:
        s, k = self.s, self.keys
        self.act_pub = s.declare_publisher(k.act(self.id), congestion_control=zenoh.CongestionControl.BLOCK)
        self.report_pub = s.declare_publisher(k.report(self.id), congestion_control=zenoh.CongestionControl.BLOCK)
        sub = s.declare_subscriber(k.sense(self.id), self.on_sense)
        # Viewers ask for the table by a put on qtable/req; the main thread publishes it, so the
        # sense callback never waits on it. Known cost (measured, cause not pinned down): once an
        # agent sends on this key to a viewer, its RSS rises once by ~27 MiB (to ~57 MiB), for
        # payloads of 4 KB as for 18 KB; agents nobody inspects stay at ~29 MiB.
        self.q_pub = s.declare_publisher(k.qtable(self.id), congestion_control=zenoh.CongestionControl.DROP)
        self.q_wanted = threading.Event()
        qreq = s.declare_subscriber(k.qtable_request(self.id), lambda _sample: self.q_wanted.set())
        done = s.declare_subscriber(k.done, self.on_done)
        token = s.liveliness().declare_token(k.alive_agent(self.id))
        quiet_gc()
        next_ckpt = self.learner.steps + self.checkpoint_every
        self.report(self.snapshot(), final=False)  # viewers see the agent (and its RSS) at once
        last_report = time.monotonic()
        try:
            while not self.stop.wait(0.25):
                if self.q_wanted.is_set():
                    self.q_wanted.clear()
                    self.publish_qtable()
                if self.learner.steps >= next_ckpt:
                    q = self.snapshot()
                    self.save(q)
                    self.report(q, final=False)
                    last_report = time.monotonic()
                    next_ckpt = self.learner.steps + self.checkpoint_every
                elif time.monotonic() - last_report >= REPORT_EVERY_S:
                    self.report(self.snapshot(), final=False)
                    last_report = time.monotonic()
        finally:
            sub.undeclare()
            q = self.snapshot()
            self.report(q, final=True)  # first the monitor (it waits for it), then the disk
            self.save(q)
            token.undeclare()  # after the final report: the monitor knows whose report it is
            qreq.undeclare()
            done.undeclare()
            time.sleep(0.05)  # let the final report leave before the session closes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="fleet agent", description="Run one learner that joins a world.")
    learner_args(p, "agent-<id>.qtable is")
    p.add_argument("--id", type=int, required=True, help="this agent's id")
    for name in ("exploration", "alpha", "gamma"):
        p.add_argument(f"--{name}", type=float, default=None, help="override the fleet's value")
    p.add_argument("--approach", default=None)
    p.add_argument("--lookahead", default=None)

    def body(a, stop, open_client) -> None:
        if a.id < 0:
            raise ConfigError(f"agent id must be non-negative, got {a.id}")
        overrides = {k: getattr(a, k) for k in ("exploration", "alpha", "gamma", "approach", "lookahead")
                     if getattr(a, k) is not None}
        initial = Path(a.initial) / f"agent-{a.id}.qtable" if a.initial else None
        with open_client() as session:
            AgentNode(session, a.run, a.id, Path(a.checkpoint_dir) / f"agent-{a.id}.qtable", stop, overrides,
                      a.config_timeout, resume=not a.no_resume, initial=initial).run()

    return learner_main(p, argv, body)


if __name__ == "__main__":
    sys.exit(main())
