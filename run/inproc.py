"""`fleet run --transport inproc`: world, learners and metrics in one process.

The same World, learners, Metrics, Clock and tick cycle (``fleet.world.cycle.run_ticks``) as
the Zenoh processes; only the driver differs: here the learners are objects of this process,
stepped as soon as the scans are sensed, so no action is ever late. From ``BATCH_MIN``
learners on (``--batch auto``, where supported) they are stepped together with numpy
(``fleet.host.batch.stepper_of``), bit for bit the same learners: same run, same digest.
"""

from __future__ import annotations

import threading
import time

from fleet.agent.learner import build_learner, load_initial
from fleet.agent.negotiation import AdviceBoard, NegotiationBus, decide, predicted
from fleet.host.batch import stepper_of
from fleet.mediator.jams import Mediator
from fleet.monitor.metrics import Metrics
from fleet.monitor.rundir import RunDir
from fleet.monitor.summary import build_summary, negotiation_figures, run_digest
from fleet.run.progress import Progress
from fleet.runtime import peak_rss_mb
from fleet.wire.learner_config import reads_goal
from fleet.wire.messages import encode
from fleet.wire.spec import RunSpec
from fleet.world.clock import Clock
from fleet.world.cycle import run_ticks
from fleet.world.outbox import events_row, obstacle_count, snapshot_every, snapshot_message
from fleet.world.sim import World

__all__ = [
    "InprocDriver",
    "run_inproc",
]


class InprocDriver:
    """The tick cycle's driver for learners in this process (``fleet.world.cycle.Driver``)."""

    def __init__(
        self,
        spec: RunSpec,
        world: World,
        metrics: Metrics,
        out: RunDir,
        progress: Progress,
        recorder=None,
        batch: str = "auto",
    ) -> None:
        self.spec, self.metrics, self.out, self.progress = spec, metrics, out, progress
        self.world, self.recorder = world, recorder
        self.snap_every = snapshot_every(spec.world.tick_rate)
        self.last_decision: dict = {}
        learners = {aid: build_learner(spec.world.to_dict(), spec.learner, aid) for aid in world.ids}
        if spec.qtables_in is not None:
            for aid, lr in learners.items():
                load_initial(lr, spec.qtables_in / f"agent-{aid}.qtable")
        self.learners = stepper_of(learners, spec.learner, spec.world.sensor_range, batch)
        self.reads_goal = reads_goal(spec.learner)
        self.per_second = max(1, int(round(spec.world.tick_rate)))
        self._decisions: dict = {}
        self.mediator = self.board = None
        if spec.learner.mediated:  # a mediator's advice from the world's snapshots, as over Zenoh
            steer = spec.learner.mediation == "steer"
            self.mediator, self.board = Mediator(steer=steer), AdviceBoard(spec.world.turn_deg)
        self.bus = None
        if spec.learner.negotiate:  # agent-to-agent negotiation, the same rule as over Zenoh
            w = spec.world
            lc = spec.learner
            self.bus = NegotiationBus(
                w.speed,
                w.turn_deg,
                lc.claim_radius,
                lc.cell_size,
                w.wait_enabled,
                lc.yield_by,
                lc.priority,
                lc.rotate_ticks,
            )

    def _goals(self, sensing) -> dict:
        """The goal readings for learners that read them (fleet.baggage.cargo), as ``step`` takes
        them, and the carts' tasks for learners with a delivery reward."""
        if not self.reads_goal:
            return {}
        return (
            {"goals": sensing.goals, "jobs": sensing.tasks}
            if self.spec.learner.delivery
            else {"goals": sensing.goals}
        )

    def between_ticks(self) -> None:
        pass

    def paused(self) -> bool:
        return False

    def idle(self, period: float) -> None:  # never paused
        pass

    def deliver(self, sensing) -> float:
        ids = sensing.ids
        extra, heard = self._goals(sensing), None
        if (
            self.bus is not None and self.spec.learner.intents_ahead
        ):  # neighbours' intents into the look-ahead
            heard = self.bus.hear(sensing.tick, ids, sensing.poses, sensing.respawned)
            turn = self.spec.world.turn_deg
            extra["predicted"] = [predicted(h, p, turn) for h, p in zip(heard, sensing.poses)]
        if sensing.bumps is not None and any(sensing.bumps):  # (contact block: the carts' bumpers)
            extra["bumps"] = sensing.bumps
        acts, rewards, _ = self.learners.step(
            ids, sensing.counts, sensing.flat_b, sensing.flat_d, sensing.n_obstacles, **extra
        )
        board = self.board if self.board is not None and self.board.advice is not None else None
        if self.bus is not None:
            acts = self.bus.tick(sensing.tick, ids, sensing.poses, acts, sensing.respawned, board, heard)
        elif board is not None:
            t, wait = sensing.tick, self.spec.world.wait_enabled
            poses = sensing.poses or [None] * len(
                ids
            )  # (with odometry: a steered agent turns toward its heading)
            acts = [decide(a, aid, t, board, wait, None, p) for aid, a, p in zip(ids, acts, poses)]
        if self.world.cargo is not None:  # the idle carts' answers to the stations' calls
            self.world.cargo.answer_here(sensing.tick, ids, sensing.poses, sensing.tasks)
        self.metrics.record_rewards(sensing.tick, ids, rewards)
        self._decisions = dict(zip(ids, zip(acts, rewards)))
        return time.perf_counter()

    def collect(self, sensing, deadline: float) -> tuple[dict, dict]:
        d = self._decisions
        return {aid: a for aid, (a, _) in d.items()}, d

    def stepped(self, ev, decisions: dict) -> None:
        m = self.metrics
        m.record_events(ev)
        if self.mediator is not None and self.world.tick % self.snap_every == 0:
            self._mediate()
        rec = self.recorder
        if rec is not None:  # the messages a Zenoh world would send, to the recorder's thread
            w = self.world
            self.last_decision.update(decisions)
            rec.put_events(ev.tick, events_row(ev, decisions, obstacle_count(w)))  # (encoded by the recorder)
            if w.tick % self.snap_every == 0:
                rec.put("world/snapshot", snapshot_message(w, self.last_decision), w.tick)
        if (ev.tick + 1) % self.per_second == 0:
            self.out.append_series(m.rows())
            t = m.total
            figures = {"collisions": t.collisions, "leaves": t.leaves}
            cargo = self.world.cargo
            if cargo is not None:  # a scenario's run: its bags first
                b = cargo.figures(self.world.tick)
                figures = {"bags": b["delivered"], "per h": b["per_hour"], "waiting": b["waiting"], **figures}
            self.progress.update(ev.tick + 1, figures)

    def _mediate(self) -> None:
        """What a mediator would advise on the snapshot a Zenoh world publishes now."""
        a = self.world.snapshot()["agents"]
        got = self.mediator.see(self.world.tick, a["id"], a["xy"], a["heading"], a["waiting"])
        if got is not None:
            self.board.hear(got, self.world.tick)  # (this mediator's own: always in the window)

    def save_qtables(self, tick: int) -> None:
        ls = self.learners
        for aid in ls.learners:
            ls.table(aid).save(
                self.out.qtable_path(aid), self.spec.learner.approach, {"agent": aid, "tick": tick}
            )

    def record_learners(self, tick: int, final: bool = False) -> None:
        """What the learners would send at a checkpoint: each one's table, and its report."""
        rec, approach, ls = self.recorder, self.spec.learner.approach, self.learners
        rss = peak_rss_mb()
        for aid in ls.learners:
            q = ls.table(aid)
            rec.put(
                f"agent/{aid}/checkpoint",
                encode("checkpoint", t=tick, approach=approach, states=q.n_states, q=q.q, visits=q.visits),
                tick,
            )
            rec.put(
                f"agent/{aid}/report",
                encode(
                    "report",
                    steps=ls.steps(aid),
                    q=q.digest().hex(),
                    coverage=q.coverage(),
                    rss=rss,
                    final=final,
                    rej=0,
                    t=tick,
                ),
                tick,
            )

    def digests(self) -> dict:
        ls = self.learners
        return {aid: ls.digest(aid)[0] for aid in ls.learners}


def run_inproc(
    spec: RunSpec,
    stop: threading.Event | None = None,
    progress: bool = True,
    write_qtables: bool = True,
    record: bool = False,
    batch: str = "auto",
) -> dict:
    """Run to ``spec.duration`` (or until ``stop`` is set); write the run directory and
    return the summary. ``write_qtables=False`` skips the Q-table files (experiments);
    ``record`` writes ``run.mcap`` (fleet.recording) from a process of its own; ``batch``
    (auto, on, off) is how the learners are stepped (``fleet.host.batch.use_batch``)."""
    stop = stop or threading.Event()
    w = spec.world
    world = World(w, stop=stop)
    metrics = Metrics(w.tick_rate)
    out = RunDir(spec.out_dir)
    out.write_json("config.json", spec.to_dict())
    prog = Progress(spec.total_ticks, w.tick_rate, enabled=progress)
    recorder = None
    if record:
        from fleet.recording import next_segment  # lazy: only when this feature is on
        from fleet.recording.recorder import RecorderProcess  # lazy: only when this feature is on

        # a process of its own: this one's core is the run's
        recorder = RecorderProcess(next_segment(spec.out_dir), spec.run, w.tick_rate, recorder="inproc")
        recorder.put(
            "world/config",
            encode(
                "config",
                world=w.to_dict(),
                learner=spec.learner.to_dict(),
                clock=spec.clock,
                run=spec.run,
                duration=spec.duration,
                checkpoint_every=spec.checkpoint_every,
            ),
            0,
        )
    driver = InprocDriver(spec, world, metrics, out, prog, recorder, batch)

    def checkpoint() -> None:
        if write_qtables:
            driver.save_qtables(world.tick)
        if recorder is not None:
            driver.record_learners(world.tick)

    clock = Clock(w.tick_rate, spec.clock == "realtime")
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        run_ticks(
            world,
            clock,
            driver,
            stop,
            spec.total_ticks,
            spec.checkpoint_every,
            checkpoint if (write_qtables or recorder is not None) else None,
        )
    except BaseException:
        if recorder is not None:
            recorder.close()  # what was recorded stays readable
        raise
    finally:
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        prog.done()
        out.append_series(metrics.rows(final=True))
        out.close()
        if write_qtables:
            driver.save_qtables(world.tick)
        if recorder is not None:
            driver.record_learners(world.tick, final=True)
    rss = peak_rss_mb()
    ticks = world.tick
    summary = build_summary(
        run=spec.run,
        approach=spec.learner.approach,
        learner=spec.learner.learner,
        agents=w.n_agents,
        obstacles=int((~world.obs_border).sum()),
        border_obstacles=int(world.obs_border.sum()),
        ticks=ticks,
        tick_rate=w.tick_rate,
        wall=wall,
        totals=metrics.totals(),
        deadline_misses=0,
        processes=1,
        rss_mb={"world": rss, "monitor": rss, "agent_max": rss},
        digest=run_digest(world.digest_bytes(), driver.digests()),
        transport="inproc",
        clock=spec.clock,
        seed=w.seed,
        out=str(spec.out_dir),
        cpu_seconds=round(cpu, 3),
        **({} if world.cargo is None else {"bags": world.cargo.figures(ticks)}),
        **(
            {}
            if driver.bus is None
            else {
                "negotiation": negotiation_figures(
                    driver.bus.sent,
                    driver.bus.heard,
                    driver.bus.yields,
                    metrics.totals()["agent_seconds"] * w.tick_rate,
                )
            }
        ),
        **(
            {}
            if driver.mediator is None
            else {
                "mediator": {
                    "advice": driver.mediator.advised,
                    "told_to_wait": driver.mediator.told_to_wait,
                    "steered": driver.mediator.steered,
                }
            }
        ),
    )
    if recorder is not None:
        recorder.put(
            "world/done",
            encode(
                "done",
                t=ticks,
                digest=world.digest_bytes().hex(),
                obs=summary["obstacles"],
                border=summary["border_obstacles"],
                late=0,
                rej=0,
                wall=wall,
                rss=rss,
                reason="duration" if ticks == spec.total_ticks else "stopped",
                miss=0,
            ),
            ticks,
        )
        summary["recording"] = recorder.close(summary)
    out.write_agents(metrics)
    out.write_json("summary.json", summary)
    return summary
