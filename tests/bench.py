"""Benchmarks that print figures (never timed tests). `make bench` or `python -m tests.bench`.

  inproc    in-process lockstep ticks per wall second, 25 agents, 250 obstacles + border
  world     the world's step (sensing included) alone, as agents and obstacles grow
  zenoh     the fleet over Zenoh against the echo floor of ../shared/tools/echo_fleet.py, in
            the same run: lockstep ticks/s with 25 agent processes, realtime 125 Hz deadline
            misses over 60 s, peak RSS of every kind of process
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


ECHO = Path(__file__).resolve().parents[2] / "shared" / "tools" / "echo_fleet.py"


def echo_floor(agents: int, ticks: int) -> dict | None:
    """The transport's floor on this machine (agents that only echo), or None without the tool."""
    import subprocess

    if not ECHO.exists():
        return None
    r = subprocess.run([sys.executable, str(ECHO), "run", str(agents), str(ticks)], capture_output=True,
                       text=True, timeout=900)
    return json.loads(r.stdout.strip().splitlines()[-1])


def fleet_summary(*args: str) -> dict:
    import subprocess

    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run([sys.executable, "-m", "cli.main", "run", "--json", "--no-progress", "--out",
                            str(Path(d) / "run"), *args], capture_output=True, text=True, timeout=1800)
        if r.returncode != 0:
            raise SystemExit(f"fleet run failed: {r.stderr[-2000:]}")
        return json.loads(r.stdout)


def bench_zenoh(agents: int = 25, ticks: int = 3000, realtime_s: float = 60.0) -> list[dict]:
    out = []
    floor = echo_floor(agents, ticks)
    lock = fleet_summary("--clock", "lockstep", "--agents", str(agents), "--duration", str(ticks / 125), "--seed", "1")
    row = {"bench": "zenoh_lockstep", "agents": agents, "ticks": lock["ticks"], "ticks_per_s": lock["ticks_per_second"],
           "echo_floor_ticks_per_s": floor and floor["ticks_per_s"],
           "ratio_to_echo": floor and round(lock["ticks_per_second"] / floor["ticks_per_s"], 3),
           "rss_mb": lock["rss_mb"]}
    out.append(row)
    print(json.dumps(row), flush=True)
    rt = fleet_summary("--clock", "realtime", "--agents", str(agents), "--duration", str(realtime_s), "--seed", "1")
    row = {"bench": "zenoh_realtime", "agents": agents, "tick_rate": 125, "sim_seconds": rt["sim_seconds"],
           "wall_seconds": rt["wall_seconds"], "decisions": rt["decisions"], "deadline_misses": rt["deadline_misses"],
           "miss_rate": round(rt["deadline_misses"] / max(1, rt["decisions"] + rt["deadline_misses"]), 6),
           "rss_mb": rt["rss_mb"]}
    out.append(row)
    print(json.dumps(row), flush=True)
    return out


def main(argv: list[str]) -> None:
    which = argv or ["inproc", "world"]
    if "inproc" in which:
        for ap in ("angle-distance", "cardinal"):
            print(json.dumps(bench_inproc(approach=ap)), flush=True)
    if "zenoh" in which:
        bench_zenoh()
    if "world" in which:
        for a, o in ((25, 250), (100, 1000), (250, 2500), (1000, 10000)):
            print(json.dumps(bench_world(a, o)), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
