"""`fleet run --transport inproc`: world, learners and metrics in one process.

The same World, SarsaLearner and Metrics objects the Zenoh processes use, called in the
tick cycle of world/sim.py. Lockstep runs as fast as it can; realtime paces ticks on the
wall clock (here every learner answers within its tick, so there are no deadline misses).
"""

from __future__ import annotations

import threading
import time

from fleet.agent.encoders import Motion
from fleet.agent.learner import SarsaLearner, agent_rng
from fleet.agent.qtable import QTable
from fleet.cli.progress import Progress
from fleet.monitor.metrics import Metrics
from fleet.monitor.rundir import RunDir
from fleet.monitor.summary import build_summary, run_digest
from fleet.wire.spec import RunSpec
from fleet.world.sim import World

from fleet.runtime import peak_rss_mb


def make_learner(spec: RunSpec, agent_id: int) -> SarsaLearner:
    """A learner for one agent, resumed from ``spec.qtables_in`` when a table is there."""
    w = spec.world
    motion = Motion(w.speed, w.turn_deg)
    learner = SarsaLearner(spec.learner, motion, agent_rng(w.seed, agent_id), w.sensor_range)
    if spec.qtables_in is not None:
        path = spec.qtables_in / f"agent-{agent_id}.qtable"
        if path.exists():
            learner.q, _ = QTable.load(path, spec.learner.approach, learner.encoder.n_states)
    return learner


def run_inproc(spec: RunSpec, stop: threading.Event | None = None, progress: bool = True,
               write_qtables: bool = True) -> dict:
    """Run to ``spec.duration`` (or until ``stop`` is set); write the run directory and
    return the summary. ``write_qtables=False`` skips the Q-table files (experiments)."""
    stop = stop or threading.Event()
    w = spec.world
    world = World(w)
    learners = {aid: make_learner(spec, aid) for aid in world.ids}
    metrics = Metrics(w.tick_rate)
    out = RunDir(spec.out_dir)
    out.write_json("config.json", spec.to_dict())
    total = spec.total_ticks
    prog = Progress(total, w.tick_rate, enabled=progress)
    period = 1.0 / w.tick_rate
    t0 = time.perf_counter()
    ticks = 0
    try:
        while (total is None or ticks < total) and not stop.is_set():
            sensing = world.sense()
            actions = {}
            tick = sensing.tick
            for aid, b, d in zip(sensing.ids, sensing.bearings, sensing.distances):
                dec = learners[aid].step(b, d)
                actions[aid] = dec.action
                metrics.record_reward(aid, tick, dec.reward)
            ev = world.step(actions)
            metrics.record_tick(ev.tick, ev.decided, ev.collided, ev.entered, ev.left, ev.moved, ev.step, ev.present)
            ticks += 1
            if ticks % 125 == 0:
                out.append_series(metrics.rows())
                if write_qtables and ticks % spec.checkpoint_every == 0:
                    for aid, lr in learners.items():
                        lr.q.save(out.qtable_path(aid), spec.learner.approach, {"agent": aid, "tick": ticks})
                t = metrics.total
                prog.update(ticks, {"collisions": t.collisions, "leaves": t.leaves})
            if spec.clock == "realtime":
                delay = t0 + ticks * period - time.perf_counter()
                if delay > 0:
                    stop.wait(delay)
    finally:
        wall = time.perf_counter() - t0
        prog.done()
        out.append_series(metrics.rows(final=True))
        out.close()
        if write_qtables:
            for aid, lr in learners.items():
                lr.q.save(out.qtable_path(aid), spec.learner.approach, {"agent": aid, "tick": ticks})
    totals = metrics.totals()
    rss = peak_rss_mb()
    summary = build_summary(
        run=spec.run, approach=spec.learner.approach, agents=w.n_agents,
        obstacles=int((~world.obs_border).sum()), border_obstacles=int(world.obs_border.sum()), ticks=ticks,
        tick_rate=w.tick_rate, wall=wall, totals=totals, deadline_misses=0, processes=1,
        rss_mb={"world": rss, "monitor": rss, "agent_max": rss},
        digest=run_digest(world.digest_bytes(), {aid: lr.q.digest() for aid, lr in learners.items()}),
        transport="inproc", clock=spec.clock, seed=w.seed, out=str(spec.out_dir))
    out.write_agents(metrics)
    out.write_json("summary.json", summary)
    return summary
