"""A learner host: many learners in one process (a gateway computer), one zenoh client.

Where one onboard computer per cart is too many processes, a host carries a range of agent
ids. Each learner is exactly the one of `agent.node` (same generator, same Q-table file,
same checkpoints, same reports), so a run gives the same ``digest`` either way; what
changes is the transport: the world sends one ``hsense`` message per host per tick with the
scans of all its deciding agents, and the host answers with one ``hact`` (docs/protocol.md).
The learners step in the subscriber's callback, in id order; the main thread checkpoints,
reports (spread over the report interval so no tick waits on a burst of them) and publishes
Q-tables on request.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import zenoh
from fleet.agent.node import REPORT_EVERY_S, build_learner, ends_our_run, learner_args, learner_main, say, start_from
from fleet.agent.qtable import QTable
from fleet.wire.errors import ConfigError, ProtocolError
from fleet.wire.keys import Keys, is_host_id
from fleet.wire.messages import MAX_AGENT_ID, decode, encode, f64_list, fresh_tick

from fleet.runtime import peak_rss_mb, quiet_gc

#: Most learners one host may carry.
MAX_HOSTED = 100_000
#: From this many learners on, a host steps them with numpy (host/batch.py) when it can: the
#: measured break-even is about 25 (docs/performance.md).
BATCH_MIN = 32


def parse_ids(text: str) -> list[int]:
    """Agent ids from ``"0-249"``, ``"3"`` or ``"0-9,20,30-39"``: sorted, unique; ConfigError
    says what is wrong."""
    ids: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()):
            raise ConfigError(f"agent ids must look like 0-249 or 0-9,20,30-39, got {text!r}")
        a, b = int(lo), int(hi) if sep else int(lo)
        if a > b:
            raise ConfigError(f"agent id range {part!r} is empty (start above end)")
        if b > MAX_AGENT_ID or b - a + len(ids) >= MAX_HOSTED:
            raise ConfigError(f"agent ids {text!r}: at most {MAX_HOSTED} ids up to {MAX_AGENT_ID}")
        ids.update(range(a, b + 1))
    return sorted(ids)


class Hosted:
    """One learner of a host, with its own checkpoint file and report schedule."""

    __slots__ = ("id", "learner", "checkpoint", "last_tick", "next_ckpt", "report_pub", "q_pub", "batch", "k")

    def __init__(self, aid: int, learner, checkpoint: Path) -> None:
        self.id = aid
        self.learner = learner
        self.checkpoint = checkpoint
        self.last_tick = -1
        self.next_ckpt = 0
        self.batch = None  # the BatchLearners that steps it, if the host is vectorised
        self.k = -1        # its row there

    def snapshot(self) -> QTable:
        if self.batch is not None:
            return self.batch.qtable(self.k)
        q = self.learner.q
        return QTable(q.n_states, q.q[:], q.visits[:])

    @property
    def steps(self) -> int:
        return int(self.batch.steps[self.k]) if self.batch is not None else self.learner.steps


class HostNode:
    def __init__(self, session: zenoh.Session, run: str, ids: list[int], host: str, checkpoint_dir: Path,
                 stop: threading.Event, overrides: dict | None = None, config_timeout: float = 30.0,
                 resume: bool = True, initial: Path | None = None, batch: str = "auto") -> None:
        if not ids:
            raise ConfigError("a learner host needs at least one agent id")
        if not is_host_id(host):
            raise ConfigError(f"host id must be 1-64 letters, digits, '-' or '_', got {host!r}")
        self.s = session
        self.keys = Keys(run)
        self.host = host
        self.stop = stop
        from fleet.wire.transport import fetch_config

        cfg = fetch_config(session, self.keys, config_timeout, stop)
        self.learners: dict[int, Hosted] = {}
        for aid in ids:
            lconf, learner, self.checkpoint_every = build_learner(cfg, aid, overrides)
            ckpt = Path(checkpoint_dir) / f"agent-{aid}.qtable"
            start_from(learner, ckpt, resume, Path(initial) / f"agent-{aid}.qtable" if initial else None, aid)
            self.learners[aid] = Hosted(aid, learner, ckpt)
        self.approach = lconf.approach
        self.batch = None
        if batch not in ("auto", "on", "off"):
            raise ConfigError(f"--batch must be auto, on or off, got {batch!r}")
        from fleet.host.batch import supports

        if batch == "on" and not supports(lconf):
            raise ConfigError(f"no batch learners for {lconf.approach} with the {lconf.lookahead} look-ahead")
        if batch == "on" or (batch == "auto" and len(ids) >= BATCH_MIN and supports(lconf)):
            from fleet.host.batch import BatchLearners

            hosted = list(self.learners.values())
            first = hosted[0].learner
            self.batch = BatchLearners(lconf, first.motion, [h.learner.rng for h in hosted],
                                       float(cfg["world"]["sensor_range"]), [h.learner.q for h in hosted])
            for k, h in enumerate(hosted):
                h.batch, h.k = self.batch, k
                h.learner.q = None  # the batch holds the table now
        self.rejected = 0
        self.q_wanted: set[int] = set()
        self.last_tick = -1
        self.epoch: int | None = None

    def on_sense(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("hsense", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        t = m["t"]
        learners = self.learners
        e = m.get("e")
        if e is not None and e != self.epoch:
            if self.epoch is not None:
                for h in learners.values():
                    h.last_tick = -1  # a new world process (restarted): its ticks start afresh
            self.epoch = e
        if self.batch is not None:
            self._step_batch(m, t)
            return
        ids, acts, rewards, states = [], [], [], []
        fb, fd = f64_list(m["b"]).tolist(), f64_list(m["d"]).tolist()
        at = 0
        for aid, n in zip(m["ids"], m["n"]):
            b, d = fb[at:at + n], fd[at:at + n]
            at += n
            h = learners.get(aid)
            if h is None or not fresh_tick(t, h.last_tick):
                self.rejected += 1  # not ours, or a stale, repeated or absurdly future tick
                continue
            h.last_tick = t
            dec = h.learner.step(b, d)
            ids.append(aid)
            acts.append(dec.action)
            rewards.append(dec.reward)
            states.append(dec.state)
        self.last_tick = max(self.last_tick, t)
        if ids:
            self.act_pub.put(encode("hact", t=t, ids=ids, a=acts, r=rewards, s=states))

    def _step_batch(self, m: dict, t: int) -> None:
        import numpy as np

        learners = self.learners
        ids, counts = m["ids"], m["n"]
        hs = [learners.get(aid) for aid in ids]
        ok = [h is not None and fresh_tick(t, h.last_tick) for h in hs]
        fb, fd = np.frombuffer(m["b"], dtype="<f8"), np.frombuffer(m["d"], dtype="<f8")
        cnt = np.array(counts, dtype=np.int64)
        if not all(ok):
            self.rejected += ok.count(False)  # not ours, or a stale, repeated or absurdly future tick
            keep = np.array(ok, dtype=bool)
            entries = np.repeat(keep, cnt)
            fb, fd, cnt = fb[entries], fd[entries], cnt[keep]
            ids = [aid for aid, good in zip(ids, ok) if good]
            hs = [h for h, good in zip(hs, ok) if good]
            if not ids:
                return
        for h in hs:
            h.last_tick = t
        acts, rewards, states = self.batch.step(np.array([h.k for h in hs], dtype=np.int64), cnt, fb, fd)
        self.last_tick = max(self.last_tick, t)
        self.act_pub.put(encode("hact", t=t, ids=ids, a=acts, r=rewards, s=states))

    def on_done(self, sample: zenoh.Sample) -> None:
        if ends_our_run(sample, self.last_tick):
            self.stop.set()
        else:
            self.rejected += 1

    def on_qtable_request(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
        except ProtocolError:
            return
        if aid in self.learners:
            self.q_wanted.add(aid)

    def save(self, h: Hosted, q: QTable) -> None:
        q.save(h.checkpoint, self.approach, {"agent": h.id, "tick": h.last_tick})

    def report(self, h: Hosted, q: QTable | None, final: bool, rss: float) -> None:
        """Learner h's report; ``q``: its table if at hand, else digested where it lives."""
        if q is not None:
            digest, coverage = q.digest(), q.coverage()
        elif h.batch is not None:
            digest, coverage = h.batch.digest_and_coverage(h.k)
        else:
            t = h.snapshot()
            digest, coverage = t.digest(), t.coverage()
        h.report_pub.put(encode(
            "report", steps=h.steps, q=digest.hex(), coverage=coverage, rss=rss,
            final=final, rej=self.rejected, t=max(0, h.last_tick)))

    def run(self) -> None:
        s, k = self.s, self.keys
        hosted = list(self.learners.values())
        for i, h in enumerate(hosted):
            h.report_pub = s.declare_publisher(k.report(h.id), congestion_control=zenoh.CongestionControl.BLOCK)
            h.q_pub = s.declare_publisher(k.qtable(h.id), congestion_control=zenoh.CongestionControl.DROP)
            # staggered over the interval, so the learners' checkpoints do not all fall in one second
            h.next_ckpt = h.steps + self.checkpoint_every - i * self.checkpoint_every // len(hosted)
        self.act_pub = s.declare_publisher(k.host_act(self.host), congestion_control=zenoh.CongestionControl.BLOCK)
        sub = s.declare_subscriber(k.host_sense(self.host), self.on_sense)
        qreq = s.declare_subscriber(k.qtable_request_all, self.on_qtable_request)
        done = s.declare_subscriber(k.done, self.on_done)
        tokens = [s.liveliness().declare_token(k.alive_agent(h.id, self.host)) for h in hosted]
        say(f"host {self.host}: {len(hosted)} learners ({hosted[0].id}..{hosted[-1].id}), "
            f"{'batch (numpy)' if self.batch is not None else 'scalar'}")
        quiet_gc()
        # Reports are spread over the interval: each pass of the loop reports the next slice.
        pass_s = 0.02
        per_pass = max(1, -(-len(hosted) * pass_s // REPORT_EVERY_S))
        cursor = 0
        try:
            while not self.stop.wait(pass_s):
                rss = peak_rss_mb()  # one read of /proc per pass, not one per learner
                while self.q_wanted:
                    h = self.learners[self.q_wanted.pop()]
                    q = h.snapshot()
                    h.q_pub.put(encode("qtable", approach=self.approach, states=q.n_states, q=q.q, visits=q.visits))
                for _ in range(int(per_pass)):
                    h = hosted[cursor]
                    cursor = (cursor + 1) % len(hosted)
                    q = None
                    if h.steps >= h.next_ckpt:
                        q = h.snapshot()
                        self.save(h, q)
                        h.next_ckpt = h.steps + self.checkpoint_every
                    self.report(h, q, final=False, rss=rss)
        finally:
            sub.undeclare()
            final = [(h, h.snapshot()) for h in hosted]
            rss = peak_rss_mb()
            for h, q in final:
                self.report(h, q, final=True, rss=rss)  # first the monitor (it waits for them), then the disk
            for h, q in final:
                self.save(h, q)
            for t in tokens:
                t.undeclare()  # after the final reports: the monitor knows whose reports they are
            qreq.undeclare()
            done.undeclare()
            time.sleep(0.05)  # let the final reports leave before the session closes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="fleet agent --ids", description="Run a learner host: many learners, one process.")
    learner_args(p, "agent-<id>.qtable files are")
    p.add_argument("--ids", required=True, help="the agent ids it carries: 0-249, or 0-9,20,30-39")
    p.add_argument("--host-id", default=None, help="this host's id (default h<lowest id>)")
    p.add_argument("--batch", default="auto", help="auto (numpy from 32 learners, where supported), on or off")

    def body(a, stop, open_client) -> None:
        ids = parse_ids(a.ids)
        host = a.host_id if a.host_id is not None else f"h{ids[0]}"
        with open_client() as session:
            HostNode(session, a.run, ids, host, Path(a.checkpoint_dir), stop, None, a.config_timeout,
                     resume=not a.no_resume, initial=Path(a.initial) if a.initial else None, batch=a.batch).run()

    return learner_main(p, argv, body)


if __name__ == "__main__":
    sys.exit(main())
