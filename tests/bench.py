"""Benchmarks that print figures (never timed tests). `make bench` or `python -m tests.bench`.

  inproc    in-process lockstep ticks per wall second, 25 agents, 250 obstacles + border
  world     the world's step (sensing included) alone, as agents and obstacles grow
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path


def bench_inproc(seconds: float = 60.0, approach: str = "angle-distance") -> dict:
    from agent.learner import LearnerConfig
    from cli.inproc import run_inproc
    from world.config import WorldConfig
    from world.spec import RunSpec

    with tempfile.TemporaryDirectory() as d:
        s = run_inproc(RunSpec(world=WorldConfig(seed=1), learner=LearnerConfig(approach=approach),
                               duration=seconds, clock="lockstep", transport="inproc", out=Path(d)),
                       progress=False)
    return {"bench": "inproc", "approach": approach, "agents": 25, "obstacles": 250,
            "ticks": s["ticks"], "ticks_per_s": s["ticks_per_second"], "rss_mb": s["rss_mb"]["world"]}


def bench_world(agents: int, obstacles: int, ticks: int = 300) -> dict:
    """World step time at the paper's density: the area grows with the agents."""
    import numpy as np

    from world.config import WorldConfig
    from world.sim import World

    scale = (agents / 25) ** 0.5
    cfg = WorldConfig(width=1184 * scale, height=761 * scale, n_agents=agents, n_obstacles=obstacles, seed=1)
    w = World(cfg)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 3, size=(ticks, agents)).tolist()
    t0 = time.perf_counter()
    for k in range(ticks):
        s = w.sense()
        row = acts[k]
        w.step({aid: row[i] for i, aid in enumerate(s.ids)})
    dt = (time.perf_counter() - t0) / ticks
    return {"bench": "world_step", "agents": agents, "obstacles": obstacles, "step_ms": round(dt * 1e3, 3)}


def main(argv: list[str]) -> None:
    which = argv or ["inproc", "world"]
    if "inproc" in which:
        for ap in ("angle-distance", "cardinal"):
            print(json.dumps(bench_inproc(approach=ap)), flush=True)
    if "world" in which:
        for a, o in ((25, 250), (100, 1000), (250, 2500), (1000, 10000)):
            print(json.dumps(bench_world(a, o)), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
