"""The learner process: one agent (an onboard computer) or a learner host (many), one Zenoh client.

Lean by design: stdlib, msgpack, zenoh and the pure learner; no numpy, no typer (the
paper's whole simulator ran in under 30 MB). It asks the world for its configuration,
starts each learner from its checkpoint (or an initial table, or zeros), then answers every
tick inside the subscriber's callback: one agent gets a ``sense`` on its own key and answers
with an ``act`` (one decode, one SARSA step, one put); a host gets one ``hsense`` for all its
agents and answers with one ``hact``, its learners stepped by a stepper (``agent/carry.py``,
or numpy's, which ``fleet.host`` supplies). The main thread checkpoints each learner
atomically every ``checkpoint_every`` steps and at exit, reports to the monitor about once a
second (a host spreads its learners' reports and checkpoints over the interval), and
publishes a Q-table when a viewer asks for it.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import zenoh

from fleet.agent.calls import CallBoard
from fleet.agent.carry import HostFeed, ScalarStepper, Slot
from fleet.agent.learner import LEARNERS, build_learner, load_initial
from fleet.agent.negotiation import AdviceBoard, Intent, cell_of, decide, listen_cells, near, predicted
from fleet.agent.qtable import QTable
from fleet.runtime import peak_rss_mb, quiet_gc
from fleet.wire.errors import ConfigError, LearnerError, ProtocolError, QTableError
from fleet.wire.keys import Keys, is_host_id
from fleet.wire.learner_config import LearnerConfig, reads_goal
from fleet.wire.messages import FLAG_BUMPED, FLAG_RESPAWNED, Advice, decode, encode
from fleet.wire.ticks import ends_this_run
from fleet.wire.transport import direct, fetch_config, listened

__all__ = [
    "BLOCK",
    "DROP",
    "HREPORT_MOST",
    "LearnerNode",
    "REPORT_EVERY_S",
    "main",
    "say",
]

#: Seconds between reports of one learner to the monitor (coverage, RSS, Q digest).
REPORT_EVERY_S = 1.0
#: Most learners' reports in one ``hreport`` message of a learner host.
HREPORT_MOST = 1000
BLOCK, DROP = zenoh.CongestionControl.BLOCK, zenoh.CongestionControl.DROP


def say(msg: str) -> None:
    """One log line on stderr (the logging module costs the lean process ~1 MiB)."""
    sys.stderr.write(f"{time.strftime('%H:%M:%S')} fleet.agent {msg}\n")
    sys.stderr.flush()


class LearnerNode:
    """The learners of ``ids``: with ``host`` None, one agent on its own keys; with a host id,
    a learner host. ``stepper(config, learners, world)`` makes a host's stepper (default: the
    scalar one)."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        ids: list[int],
        host: str | None,
        checkpoint_dir: Path,
        stop: threading.Event,
        overrides: dict | None = None,
        config_timeout: float = 30.0,
        resume: bool = True,
        initial: Path | None = None,
        stepper=None,
    ) -> None:
        if not ids:
            raise ConfigError("a learner process needs at least one agent id")
        if host is None and len(ids) != 1:
            raise ConfigError("more than one agent needs a host id")
        if host is not None and not is_host_id(host):
            raise ConfigError(f"host id must be 1-64 letters, digits, '-' or '_', got {host!r}")
        self.s, self.keys, self.host, self.stop = session, Keys(run), host, stop
        cfg = fetch_config(session, self.keys, config_timeout, stop)
        self.config = LearnerConfig(**{**cfg["learner"], **(overrides or {})})
        if self.config.learner not in LEARNERS and not (overrides or {}).get("learner"):
            # an onboard computer imports code named on its own command line only, never a
            # module a message names: a plug-in the world's config names needs --learner here
            raise ConfigError(
                f"the world's config names the plug-in learner {self.config.learner!r}: "
                "a learner process loads a plug-in only from its own --learner"
            )
        self.checkpoint_every = int(cfg.get("checkpoint_every") or 1250)
        self.slots: dict[int, Slot] = {}
        self.lost: set[int] = set()  # learners whose checkpoint was unreadable: they started afresh
        # a learner is not asked for a tick while it waits: the ticks it takes may jump that far
        jump = int(cfg["world"].get("wait_ticks", 10)) + 2
        for aid in ids:
            slot = Slot(
                aid,
                build_learner(cfg["world"], self.config, aid),
                Path(checkpoint_dir) / f"agent-{aid}.qtable",
                jump,
            )
            self._start(slot, resume, Path(initial) / f"agent-{aid}.qtable" if initial else None)
            self.slots[aid] = slot
        self.one = self.slots[ids[0]] if host is None else None
        self.second_sensor = bool(self.config.second_sensor)
        if self.second_sensor and not cfg["world"].get("second_sensor"):
            raise ConfigError("the learners use the second sensor, the world does not send it")
        learners = {aid: slot.learner for aid, slot in self.slots.items()}
        self.stepper = (stepper or (lambda c, ls, w: ScalarStepper(ls, c.second_sensor)))(
            self.config, learners, cfg["world"]
        )
        self.feed = HostFeed(self.slots)
        self.rejected = 0
        self.failure: str | None = None  # a learner's failure (LearnerError): the process stops with it
        self.neg = self.book = None
        if self.config.negotiate:  # agent-to-agent negotiation (agent/negotiation.py)
            from fleet.agent.negotiation import (
                IntentBook,
                Negotiator,
            )  # lazy: kept off the lean agent process

            if host is not None:
                raise ConfigError("negotiation runs with one agent per process, not on a learner host")
            if not cfg["world"].get("odometry"):
                raise ConfigError("negotiation needs the world's odometry (a world started with --negotiate)")
            w = cfg["world"]
            c = self.config
            self.neg = Negotiator(
                ids[0],
                float(w["speed"]),
                float(w["turn_deg"]),
                float(c.claim_radius),
                bool(w.get("wait_enabled", True)),
                c.yield_by,
                c.priority,
                c.rotate_ticks,
            )
            self.book = IntentBook(ahead=int(w.get("wait_ticks", 10)) + 3)  # (an agent in a Wait lags)
            self.cell_subs: dict = {}
            self.listen_since: int | None = None  # the decision from which its cells are where it is
            self.intent_pubs: dict = {}
            self.neg_sent = self.neg_heard = 0
        self.board = AdviceBoard(float(cfg["world"].get("turn_deg", 10.0))) if self.config.mediated else None
        self.reads_goal = reads_goal(self.config)  # a scenario's carts: each scan says where to go
        if self.config.mediation == "steer":  # (a mediator's headings: the agent turns toward its own)
            if host is not None:
                raise ConfigError("a steering mediator needs one agent per process, not a learner host")
            if not cfg["world"].get("odometry"):
                raise ConfigError(
                    "a steering mediator needs the world's odometry (a world started with --mediation steer)"
                )
        # a scenario's cart under the contract net: it hears the stations' calls and answers them
        # (a learner host answers for each of its idle carts, on its one hact)
        self.bids = bool(cfg["world"].get("scenario")) and cfg["world"].get("allocation") == "nearest"
        self.calls = CallBoard()  # each station's latest call
        self.wait_enabled = bool(cfg["world"].get("wait_enabled", True))
        self.last_tick = -1  # the last tick any of its learners took: a done before it is not this run's
        self.q_wanted: set[int] = set()
        self.due: list = []  # a host's reports not sent yet: (id, steps, digest, coverage, tick)

    def _start(self, slot: Slot, resume: bool, initial: Path | None) -> None:
        """Resume from the agent's own checkpoint (a restarted onboard computer), else start
        from an initial table when one is given, else from zeros (Algorithm 4, line 1). A
        checkpoint that cannot be read is set aside (``.corrupt``) and the learner starts as if
        there were none; its reports say so (``lost``), and so does the run's summary. A bad
        initial table is the user's input: QTableError, exit 2."""
        source = slot.checkpoint if resume and slot.checkpoint.exists() else initial
        try:
            meta = load_initial(slot.learner, source)
        except QTableError as e:
            if source != slot.checkpoint:
                raise
            aside = slot.checkpoint.with_name(slot.checkpoint.name + ".corrupt")
            slot.checkpoint.replace(aside)
            say(
                f"agent {slot.id}: its checkpoint is unreadable ({e}); set aside as "
                f"{aside.name}, starting afresh"
            )
            self.lost.add(slot.id)
            source = initial
            meta = load_initial(slot.learner, source)
        if meta is not None:
            say(f"agent {slot.id} loaded {source} (tick {meta.get('tick')})")

    # ------------------------------------------------------------------ callbacks
    def on_sense(self, sample: zenoh.Sample) -> None:
        """One agent's scan: one SARSA step, one action."""
        try:
            m = decode("sense", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        slot, t = self.one, m["t"]
        if self.neg is not None and "p" not in m:
            self.rejected += 1  # no odometry: negotiation cannot place the agent
            return
        if not slot.follow.take(t, m.get("e")):
            self.rejected += 1  # a repeated, stale or unconfirmed tick (TickFollower)
            return
        if self.second_sensor:
            if "o" not in m:
                self.rejected += 1  # no count of obstacles: not a scan this learner can read
                return
        if self.reads_goal and "g" not in m:
            self.rejected += 1  # no goal reading: not a scan this cart's learner can read
            return
        self.last_tick = t
        heard = self._heard(m, t) if self.neg is not None else None
        try:
            # one scan through the same adapter as a learner host's (ScalarStepper: its step's arguments)
            b, d = m["b"], m["d"]
            goal = [m["g"]] if self.reads_goal else None
            job = [m.get("job")] if self.reads_goal and self.config.delivery else None
            ahead = None
            if heard is not None and self.config.intents_ahead:  # neighbours' intents into the look-ahead
                ahead = [predicted(heard, m["p"], self.neg.turn_deg)]
            obs = [m["o"]] if self.second_sensor else None
            bumps = [True] if m.get("f", 0) & FLAG_BUMPED else None  # (its bumper: a contact)
            (action,), (reward,), (state,) = self.stepper.step(
                [slot.id], [len(b)], b, d, obs, goal, ahead, job, bumps
            )
        except LearnerError as e:
            self._fail(e)
            return
        bid = self.calls.answer(m.get("job"), m.get("p"), t) if self.bids else None
        if self.neg is None:
            a = decide(action, slot.id, t, self.board, self.wait_enabled, None, m.get("p"))
            self.act_pub.put(encode("act", t=t, a=a, r=reward, s=state, **(bid or {})))
            return
        pose, neg, cfg = m["p"], self.neg, self.config
        a = decide(action, slot.id, t, self.board, self.wait_enabled, neg, pose, heard)
        it = neg.intent(t, pose, a)
        cell = cell_of(it.x, it.y, cfg.cell_size)
        pub = self.intent_pubs.get(cell)
        if pub is None:
            if len(self.intent_pubs) > 64:
                for old in self.intent_pubs.values():
                    old.undeclare()
                self.intent_pubs.clear()
            pub = self.intent_pubs[cell] = self.s.declare_publisher(
                self.keys.cell_intent(*cell), congestion_control=BLOCK
            )
        pub.put(encode("intent", id=it.id, t=it.t, x=it.x, y=it.y, nx=it.nx, ny=it.ny))
        self.neg_sent += 1
        # the cells for the next tick's intents, declared before the act (agent/negotiation.py)
        self._listen(listen_cells(pose, (it.nx, it.ny), neg.radius, neg.speed, cfg.cell_size))
        self.act_pub.put(encode("act", t=t, a=a, r=reward, s=state, **(bid or {})))

    def _heard(self, m: dict, t: int) -> list:
        """The neighbours' intents of tick t - 1 within reach, once this agent's cells have stood
        a whole tick (agent/negotiation.py)."""
        if self.listen_since is None or m.get("f", 0) & FLAG_RESPAWNED:
            self.listen_since = t  # listening where it is from this decision on
        if self.listen_since <= t - 2:  # its cells were in place before tick t - 1 began
            return near(
                [i for i in self.book.of(t - 1) if i.id != self.one.id],
                m["p"],
                self.neg.radius,
                self.neg.speed,
            )
        return []

    def _fail(self, e: LearnerError) -> None:
        """A learner failed: no more decisions; the process stops and says why (once)."""
        if self.failure is None:
            self.failure = str(e)
        self.stop.set()

    def _listen(self, want: set) -> None:
        """Listen to the cells of ``want``; drop the others (only the ones that change)."""
        for c in [c for c in self.cell_subs if c not in want]:
            self.cell_subs.pop(c).undeclare()
        for c in want:
            if c not in self.cell_subs:
                self.cell_subs[c] = self.s.declare_subscriber(
                    self.keys.cell_intent(*c), direct(self.on_intent)
                )

    def on_advice(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("advice", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        steer = tuple(zip(m.get("to", ()), m.get("deg", ())))
        if not self.board.hear(Advice(m["t"], m["go"], m["wait"], m["until"], steer), self.last_tick):
            self.rejected += 1  # outside the tick window, or holding too long (AdviceBoard)

    def on_call(self, sample: zenoh.Sample) -> None:
        """A pickup station's call for its oldest bag: kept until the scan of its tick."""
        try:
            m = decode("call", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        if not self.calls.hear(m):
            self.rejected += 1  # more stations than any scenario has: forged

    def on_intent(self, sample: zenoh.Sample) -> None:
        try:
            m = decode("intent", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        self.neg_heard += 1
        self.book.now = self.last_tick
        if not self.book.add(Intent(m["id"], m["t"], m["x"], m["y"], m["nx"], m["ny"])):
            self.rejected += 1  # a tick outside the window, or past the cap (IntentBook)

    def on_host_sense(self, sample: zenoh.Sample) -> None:
        """A learner host's batch of scans: every learner it carries that decides, one message back."""
        try:
            m = decode("hsense", sample.payload.to_bytes())
        except ProtocolError:
            self.rejected += 1
            return
        if self.second_sensor and m.get("o") is None:
            self.rejected += len(m["ids"])  # the second sensor's counts are missing
            return
        if self.reads_goal and "g" not in m:
            self.rejected += len(m["ids"])  # no goal readings: not scans these carts' learners can read
            return
        ok = self.feed.fresh(m)
        self.rejected += ok.count(False)  # not ours, or a stale, repeated or absurdly future tick
        ids, counts, fb, fd, obs = self.stepper.scans(m, ok)
        rows = None if all(ok) else [k for k, good in enumerate(ok) if good]  # (of m's lists, those kept)
        t, mine = m["t"], (lambda f: m[f] if rows is None else [m[f][k] for k in rows])
        flags = mine("f")
        bumps = None
        if any(flags):  # (most ticks none: at C speed)
            bumps = [f & FLAG_BUMPED for f in flags]
            bumps = bumps if any(bumps) else None
        try:
            if self.reads_goal:
                jobs = mine("job") if self.config.delivery and "job" in m else None
                acts, rewards, states = self.stepper.step(
                    ids, counts, fb, fd, obs, goals=mine("g"), jobs=jobs, bumps=bumps
                )
            else:
                acts, rewards, states = self.stepper.step(ids, counts, fb, fd, obs, bumps=bumps)
        except LearnerError as e:
            self._fail(e)
            return
        if self.board is not None and self.board.advice is not None:
            board, wait = self.board, self.wait_enabled
            acts = [decide(a, aid, t, board, wait) for aid, a in zip(ids, acts)]
        extra = {}
        if self.bids and "job" in m and "p" in m:  # each idle cart's answer to the nearest call of this tick
            extra["bid"] = self.calls.answers(ids, mine("job"), mine("p"), t)
        if ids:  # (a tick no learner took, a forged one, says nothing of where the run is)
            self.last_tick = max(self.last_tick, t)
            self.act_pub.put(encode("hact", t=t, ids=ids, a=acts, r=rewards, s=states, **extra))

    def on_done(self, sample: zenoh.Sample) -> None:
        """The world's end of the run: stop (a malformed or foreign one is counted, not obeyed)."""
        try:
            m = decode("done", sample.payload.to_bytes())
        except ProtocolError:
            m = None
        if m is not None and ends_this_run(m["t"], self.last_tick):
            self.stop.set()
        else:
            self.rejected += 1

    def on_world(self, sample: zenoh.Sample) -> None:
        """The world's liveliness token: when it goes, the next epoch may be a restarted world."""
        if sample.kind == zenoh.SampleKind.DELETE:
            for slot in self.slots.values():
                slot.follow.world_gone()

    def on_qtable_request(self, sample: zenoh.Sample) -> None:
        try:
            aid = self.keys.agent_id_of(sample.key_expr)
        except ProtocolError:
            return
        if aid in self.slots:
            self.q_wanted.add(aid)

    # ------------------------------------------------------------------ main thread
    def save(self, slot: Slot, q: QTable) -> None:
        """A checkpoint: the table to disk (atomically), and to any recorder listening."""
        q.save(slot.checkpoint, self.config.approach, {"agent": slot.id, "tick": slot.last_tick})
        if listened(slot.ck_pub):  # (a recorder; nobody else takes them)
            slot.ck_pub.put(
                encode(
                    "checkpoint",
                    t=max(0, slot.last_tick),
                    approach=self.config.approach,
                    states=q.n_states,
                    q=q.q,
                    visits=q.visits,
                )
            )

    def report(self, slot: Slot, q: QTable | None, final: bool, rss: float) -> None:
        """Slot's report; ``q``: its table if at hand, else digested where it lives (on a learner
        host, every report but the final one). A host's reports wait for ``send_reports``: one
        message for those of a pass."""
        if q is not None and (final or self.host is None):
            digest, coverage = q.digest(), q.coverage()
        else:  # where the table lives (a host's batch: digested from its arrays)
            digest, coverage = self.stepper.digest(slot.id)
        if self.host is not None:
            self.due.append((slot.id, self.stepper.steps(slot.id), digest, coverage, max(0, slot.last_tick)))
            slot.last_report = time.monotonic()
            return
        extra = {"lost": True} if slot.id in self.lost else {}
        if self.neg is not None:
            extra["neg"] = [self.neg_sent, self.neg_heard, self.neg.yields]
        slot.report_pub.put(
            encode(
                "report",
                steps=self.stepper.steps(slot.id),
                q=digest.hex(),
                coverage=coverage,
                rss=rss,
                final=final,
                rej=self.rejected,
                t=max(0, slot.last_tick),
                **extra,
            )
        )
        slot.last_report = time.monotonic()

    def send_reports(self, final: bool, rss: float) -> None:
        """A learner host's reports taken since the last call, in ``hreport`` messages of at most
        HREPORT_MOST learners (one message a pass instead of one per learner: docs/protocol.md)."""
        due, self.due = self.due, []
        for at in range(0, len(due), HREPORT_MOST):
            part = due[at : at + HREPORT_MOST]
            ids = [r[0] for r in part]
            lost = [aid for aid in ids if aid in self.lost]
            self.hreport_pub.put(
                encode(
                    "hreport",
                    ids=ids,
                    steps=[r[1] for r in part],
                    q=b"".join(r[2] for r in part),
                    coverage=[r[3] for r in part],
                    t=[r[4] for r in part],
                    rss=rss,
                    final=final,
                    rej=self.rejected,
                    **({"lost": lost} if lost else {}),
                )
            )

    def _declare(self) -> list:
        s, k = self.s, self.keys
        slots = list(self.slots.values())
        for i, slot in enumerate(slots):
            if self.host is None:  # (a host reports for all its learners on its own key)
                slot.report_pub = s.declare_publisher(k.report(slot.id), congestion_control=BLOCK)
            # Known cost (docs/performance.md): an agent that sends on this key to a viewer grows
            # once in memory; agents nobody inspects do not.
            slot.q_pub = s.declare_publisher(k.qtable(slot.id), congestion_control=DROP)
            slot.ck_pub = s.declare_publisher(k.checkpoint(slot.id), congestion_control=DROP)
            # staggered over the interval, so the learners' checkpoints do not all fall in one second
            slot.next_ckpt = (
                self.stepper.steps(slot.id) + self.checkpoint_every - i * self.checkpoint_every // len(slots)
            )
        if self.host is None:
            aid = self.one.id
            self.act_pub = s.declare_publisher(k.act(aid), congestion_control=BLOCK)
            # with negotiation, the scans and the intents are taken in the order they arrive on
            # the one link (direct callbacks; the default runs each subscriber on its own thread)
            # (and a cart's scans after the calls they follow: both in order on the one link)
            ordered = self.neg is not None or self.bids
            decl = [
                s.declare_subscriber(k.sense(aid), direct(self.on_sense) if ordered else self.on_sense),
                s.declare_subscriber(k.qtable_request(aid), self.on_qtable_request),
                s.liveliness().declare_token(k.alive_agent(aid)),
            ]
        else:
            self.act_pub = s.declare_publisher(k.host_act(self.host), congestion_control=BLOCK)
            self.hreport_pub = s.declare_publisher(k.host_report(self.host), congestion_control=BLOCK)
            # direct: the host's one link, taken in its receiving task (no thread hop: 1.07-1.15x
            # a host's lockstep ticks, docs/performance.md)
            decl = [
                s.declare_subscriber(k.host_sense(self.host), direct(self.on_host_sense)),
                s.declare_subscriber(k.qtable_request_all, self.on_qtable_request),
                *(s.liveliness().declare_token(k.alive_agent(slot.id, self.host)) for slot in slots),
            ]
            say(
                f"host {self.host}: {len(slots)} learners ({slots[0].id}..{slots[-1].id}), "
                f"{self.stepper.name}"
            )
        if self.board is not None:
            decl.append(s.declare_subscriber(k.advice, self.on_advice))
        if self.bids:
            decl.append(s.declare_subscriber(k.call_all, direct(self.on_call)))
        return [
            *decl,
            s.declare_subscriber(k.done, self.on_done),
            s.liveliness().declare_subscriber(k.alive_world, self.on_world, history=True),
        ]

    def run(self) -> None:
        decl = self._declare()  # [tick subscriber, q requests, tokens..., done]
        slots = list(self.slots.values())
        quiet_gc()
        rss = peak_rss_mb()
        for slot in slots[:1]:
            self.report(slot, None, final=False, rss=rss)  # viewers see the agent (and its RSS) at once
        host = self.host is not None
        if host:
            self.send_reports(False, rss)
        # Each pass looks at the next few learners (all of them, over REPORT_EVERY_S): a due
        # checkpoint, or a report due; a host's passes are short, so no tick waits on a burst.
        pass_s = 0.25 if len(slots) == 1 else 0.02
        per_pass = max(1, -(-len(slots) * pass_s // REPORT_EVERY_S))
        cursor = 0
        try:
            while not self.stop.wait(pass_s):
                rss = peak_rss_mb()  # one read of /proc per pass, not one per learner
                while self.q_wanted:
                    slot = self.slots[self.q_wanted.pop()]
                    q = self.stepper.table(slot.id)
                    slot.q_pub.put(
                        encode(
                            "qtable", approach=self.config.approach, states=q.n_states, q=q.q, visits=q.visits
                        )
                    )
                now = time.monotonic()
                for _ in range(int(per_pass)):
                    slot = slots[cursor]
                    cursor = (cursor + 1) % len(slots)
                    if self.stepper.steps(slot.id) >= slot.next_ckpt:
                        q = self.stepper.table(slot.id)
                        self.save(slot, q)
                        self.report(slot, q, final=False, rss=rss)
                        slot.next_ckpt = self.stepper.steps(slot.id) + self.checkpoint_every
                    elif now - slot.last_report >= REPORT_EVERY_S:
                        self.report(slot, None, final=False, rss=rss)
                if host and self.due:
                    self.send_reports(False, rss)
        finally:
            decl[0].undeclare()  # no more ticks
            final = [(slot, self.stepper.table(slot.id)) for slot in slots]
            rss = peak_rss_mb()
            self.due = []
            for slot, q in final:
                self.report(
                    slot, q, final=True, rss=rss
                )  # first the monitor (it waits for them), then the disk
            if host:
                self.send_reports(True, rss)
            for slot, q in final:
                self.save(slot, q)
            for d in decl[1:]:
                d.undeclare()  # tokens after the final reports: the monitor knows whose reports they are
            if self.neg is not None:
                for d in [*self.cell_subs.values(), *self.intent_pubs.values()]:
                    d.undeclare()
            time.sleep(0.05)  # let the final reports leave before the session closes


def main(argv: list[str] | None = None, stepper_for=None) -> int:
    """`python -m fleet.agent.node --run R --id N --connect ...` (agent/options.py); with --ids, a
    learner host. ``fleet.host.node`` passes ``stepper_for(batch, n)``, which may step a host's
    learners with numpy; here (the lean process) they are stepped one by one."""
    from fleet.agent.options import OPTIONS, placement  # lazy: kept off the lean agent process
    from fleet.options import parser  # lazy: kept off the lean agent process
    from fleet.runtime import exit_if_stuck, stop_on_signals, stuck_after, watch_parent  # lazy: likewise
    from fleet.wire.errors import FleetError, Stopped  # lazy: kept off the lean agent process
    from fleet.wire.transport import make_config, open_session  # lazy: kept off the lean agent process

    try:
        a = parser("fleet agent", "Run a learner process that joins a world.", OPTIONS).parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    stop = stop_on_signals()
    watch_parent(stop)
    exit_if_stuck(stop, stuck_after())  # (a plug-in stuck in a callback cannot keep the process alive)
    try:
        ids, host = placement(a, numpy=stepper_for is not None)
        make = stepper_for(a.batch) if stepper_for is not None and host is not None else None
        conf = make_config(
            "client", connect=a.connect, config_file=a.zenoh_config, connect_timeout=a.connect_timeout
        )
        with open_session(conf) as session:
            overrides = {"learner": a.learner} if a.learner else None
            node = LearnerNode(
                session,
                a.run,
                ids,
                host,
                a.checkpoint_dir,
                stop,
                overrides,
                a.config_timeout,
                resume=a.resume,
                initial=a.initial,
                stepper=make,
            )
            node.run()
        if node.failure is not None:
            sys.stderr.write(f"fleet: error: {node.failure}\n")
            return 2
    except Stopped:
        return 0
    except FleetError as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
