"""`fleet run --transport inproc`: world, learners and metrics in one process.

The same World, learners, Metrics, Clock and tick cycle (``fleet.world.cycle.run_ticks``) as
the Zenoh processes; only the driver differs: here the learners are objects of this process,
stepped as soon as the scans are sensed, so no action is ever late.
"""

from __future__ import annotations

import threading
import time

from fleet.agent.learner import build_learner, load_initial
from fleet.cli.progress import Progress
from fleet.monitor.metrics import Metrics
from fleet.monitor.rundir import RunDir
from fleet.monitor.summary import build_summary, run_digest
from fleet.runtime import peak_rss_mb
from fleet.wire.spec import RunSpec
from fleet.world.clock import Clock
from fleet.world.cycle import run_ticks
from fleet.world.sim import World


class InprocDriver:
    """The tick cycle's driver for learners in this process (``fleet.world.cycle.Driver``)."""

    def __init__(self, spec: RunSpec, world: World, metrics: Metrics, out: RunDir, progress: Progress) -> None:
        self.spec, self.metrics, self.out, self.progress = spec, metrics, out, progress
        self.learners = {aid: build_learner(spec.world.to_dict(), spec.learner, aid) for aid in world.ids}
        if spec.qtables_in is not None:
            for aid, lr in self.learners.items():
                load_initial(lr, spec.qtables_in / f"agent-{aid}.qtable")
        self.per_second = max(1, int(round(spec.world.tick_rate)))
        self._decisions: dict = {}

    def between_ticks(self) -> None:
        pass

    def paused(self) -> bool:
        return False

    def idle(self, period: float) -> None:  # never paused
        pass

    def deliver(self, sensing) -> float:
        learners, record = self.learners, self.metrics.record_reward
        tick = sensing.tick
        decisions = {}
        for aid, b, d in zip(sensing.ids, sensing.bearings, sensing.distances):
            dec = learners[aid].step(b, d)
            decisions[aid] = (dec.action, dec.reward)
            record(aid, tick, dec.reward)
        self._decisions = decisions
        return time.perf_counter()

    def collect(self, sensing, deadline: float) -> tuple[dict, dict]:
        d = self._decisions
        return {aid: a for aid, (a, _) in d.items()}, d

    def stepped(self, ev, decisions: dict) -> None:
        m = self.metrics
        m.record_tick(ev.tick, ev.decided, ev.collided, ev.entered, ev.left, ev.moved, ev.step, ev.present)
        if (ev.tick + 1) % self.per_second == 0:
            self.out.append_series(m.rows())
            t = m.total
            self.progress.update(ev.tick + 1, {"collisions": t.collisions, "leaves": t.leaves})

    def save_qtables(self, tick: int) -> None:
        for aid, lr in self.learners.items():
            lr.q.save(self.out.qtable_path(aid), self.spec.learner.approach, {"agent": aid, "tick": tick})


def run_inproc(spec: RunSpec, stop: threading.Event | None = None, progress: bool = True,
               write_qtables: bool = True) -> dict:
    """Run to ``spec.duration`` (or until ``stop`` is set); write the run directory and
    return the summary. ``write_qtables=False`` skips the Q-table files (experiments)."""
    stop = stop or threading.Event()
    w = spec.world
    world = World(w, stop=stop)
    metrics = Metrics(w.tick_rate)
    out = RunDir(spec.out_dir)
    out.write_json("config.json", spec.to_dict())
    prog = Progress(spec.total_ticks, w.tick_rate, enabled=progress)
    driver = InprocDriver(spec, world, metrics, out, prog)
    clock = Clock(w.tick_rate, spec.clock == "realtime")
    t0 = time.perf_counter()
    try:
        run_ticks(world, clock, driver, stop, spec.total_ticks, spec.checkpoint_every,
                          (lambda: driver.save_qtables(world.tick)) if write_qtables else None)
    finally:
        wall = time.perf_counter() - t0
        prog.done()
        out.append_series(metrics.rows(final=True))
        out.close()
        if write_qtables:
            driver.save_qtables(world.tick)
    rss = peak_rss_mb()
    ticks = world.tick
    summary = build_summary(
        run=spec.run, approach=spec.learner.approach, agents=w.n_agents,
        obstacles=int((~world.obs_border).sum()), border_obstacles=int(world.obs_border.sum()), ticks=ticks,
        tick_rate=w.tick_rate, wall=wall, totals=metrics.totals(), deadline_misses=0, processes=1,
        rss_mb={"world": rss, "monitor": rss, "agent_max": rss},
        digest=run_digest(world.digest_bytes(), {aid: lr.q.digest() for aid, lr in driver.learners.items()}),
        transport="inproc", clock=spec.clock, seed=w.seed, out=str(spec.out_dir))
    out.write_agents(metrics)
    out.write_json("summary.json", summary)
    return summary
