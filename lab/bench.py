"""`fleet bench`: speed and memory, measured side by side in one run, printed as a table.

Figures (benchmarks, never timed tests):
- in-process lockstep ticks per wall second, 25 agents, 250 obstacles plus border;
- Zenoh lockstep with 25 agent processes, and its ratio to in-process and to the echo floor;
- realtime at 125 Hz: deadline-miss rate and sense-to-action latency (p50/p99) with 25 and
  50 agent processes, and the largest fleet that holds 125 Hz with at most 1% misses;
- the echo floor of ../shared/tools/echo_fleet.py (agents that only echo), in the same run;
- the world's step time (sensing included) as agents and obstacles grow at constant density;
- peak RSS of every kind of process; messages per second on the busiest key;
- what --record costs: lockstep ticks/s with over without, realtime misses, a 300 s file's size;
- fleet.env's agent-steps per second at 25 and 1,000 agents, beside MAgent2's when installed;
- scale (issue 16): in-process lockstep with the batch learners against the scalar ones (25 and
  1,000 agents, interleaved pairs), 10,000 agents in process and on learner hosts, building a
  crowded world, refusing an impossible density;
- with ``--baseline PYTHON`` (another fleet's interpreter, e.g. an earlier commit's venv): this
  build beside that one in interleaved pairs of the same runs, with their ratio and digests.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fleet.lab.bench_table import machine_info, plot_step_times, table  # (table: what `fleet bench` prints)
from fleet.lab.peers import bench_env, bench_magent2, bench_rware, bench_vmas, env_versus, env_versus_magent2
from fleet.rules import compiled as compiled_forms
from fleet.run.inproc import run_inproc
from fleet.run.options import check_output_file
from fleet.wire.errors import ConfigError
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig
from fleet.world.sim import World

__all__ = [
    "baseline_of",
    "BASELINE_RUNS",
    "bench_baseline",
    "bench_hall_hosts",
    "bench_hosts_2000",
    "bench_inproc",
    "bench_record",
    "bench_scale",
    "bench_world",
    "BenchError",
    "ECHO",
    "echo_floor",
    "fleet_summary",
    "FULL",
    "paper_density",
    "Plan",
    "QUICK",
    "realtime",
    "run_bench",
    "SMOKE",
    "table",
]

ECHO = Path(__file__).resolve().parents[2] / "shared" / "tools" / "echo_fleet.py"


@dataclass(frozen=True)
class Plan:
    """The sizes of one bench: how long each run lasts, how many agents it has, how often it is
    repeated. ``FULL`` is `fleet bench`, ``QUICK`` `fleet bench --quick`, and ``SMOKE`` (the hidden
    `fleet bench --smoke`) the quick bench's every figure on tiny sizes: the suite's check of the
    bench's machinery, whose figures measure nothing."""

    #: the quick bench's forms: no searches for the largest fleet, no 2,000 or 10,000 agents on
    #: learner hosts, a recording's size from the in-process recorder
    quick: bool
    inproc_s: float  # in-process lockstep, 25 agents, the paper's world
    fleet: int  # agent processes of the Zenoh runs: lockstep, realtime beside the echo floor, recording
    lockstep_ticks: int
    realtime_s: float
    realtime_fleets: tuple[int, ...]
    host_counts: tuple[int, ...]  # learner hosts that the fleet's lockstep run is split across
    hosted: tuple[int, int]  # realtime at the paper's density on learner hosts: agents, agents per host
    hall: tuple[int, int]  # the baggage hall's carts on learner hosts: carts, carts per host
    world_steps: tuple[tuple[int, int, int], ...]  # the world's step: agents, obstacles, ticks timed
    env_parallel: tuple[tuple[int, int], ...]  # fleet.env's ParallelEnv: agents, steps
    magent2_steps: int
    peer_pairs: int  # interleaved pairs of each comparison with a peer
    versus_magent2: tuple[tuple[int, int], ...]  # agents, steps timed a side
    versus_rware: tuple[tuple[int, int], ...]
    versus_vmas: tuple[tuple[int, int], ...]
    record_zenoh_runs: int  # Zenoh lockstep runs with --record (a run without beside each but the first)
    record_inproc: tuple[float, int]  # in-process lockstep with and without --record: seconds, pairs
    record_realtime: tuple[float, int]  # realtime with and without --record: seconds, pairs
    record_size_s: float  # the recording of 25 agents whose size is given
    scale_pairs: tuple[tuple[int, float, int], ...]  # batch learners against scalar: agents, seconds, pairs
    scale_big: tuple[int, float]  # in-process lockstep at the paper's density: agents, seconds
    # contact block against pass, in process at the paper's density: agents, seconds, pairs
    contact_pairs: tuple[tuple[int, float, int], ...] = ((25, 20.0, 5), (1000, 4.0, 3))
    # realtime under block on learner hosts at the paper's density: agents, agents per host, seconds
    contact_hosts: tuple[int, int, float] = (2000, 1000, 60.0)


FULL = Plan(
    quick=False,
    inproc_s=60.0,
    fleet=25,
    lockstep_ticks=3000,
    realtime_s=60.0,
    realtime_fleets=(25, 50),
    host_counts=(5, 1),
    hosted=(1000, 500),
    hall=(100, 25),
    world_steps=(
        (25, 250, 300),
        (100, 1000, 300),
        (250, 2500, 300),
        (500, 5000, 300),
        (1000, 10000, 300),
        (2500, 25000, 60),
        (5000, 50000, 60),
        (10000, 100000, 60),
    ),
    env_parallel=((25, 400), (1000, 200)),
    magent2_steps=100,
    peer_pairs=3,
    # steps timed per side: 200 below 5,000 agents (60 gave 1.11-2.09 at 968, compiled; 200 gave
    # 1.42-1.53 and 1.42-1.89: docs/performance.md, "The 25-agent tick"), 60 at 10,368 (1-2 s a side)
    versus_magent2=((100, 200), (1000, 200), (10000, 60)),
    versus_rware=((10, 200), (100, 200)),
    versus_vmas=((100, 30), (1000, 30), (10000, 10)),
    record_zenoh_runs=3,
    record_inproc=(60.0, 7),
    record_realtime=(30.0, 3),
    record_size_s=300.0,
    scale_pairs=((25, 20.0, 3), (1000, 4.0, 2)),
    scale_big=(10_000, 1.0),
)

QUICK = Plan(
    quick=True,
    inproc_s=8.0,
    fleet=25,
    lockstep_ticks=750,
    realtime_s=5.0,
    realtime_fleets=(25,),
    host_counts=(5, 1),
    hosted=(200, 100),
    hall=(20, 10),
    world_steps=((25, 250, 100), (100, 1000, 100), (250, 2500, 100)),
    env_parallel=((25, 400), (1000, 60)),
    magent2_steps=30,
    peer_pairs=2,
    versus_magent2=((100, 20), (1000, 20)),
    versus_rware=((10, 50),),
    versus_vmas=((100, 10), (1000, 10)),
    record_zenoh_runs=1,
    record_inproc=(20.0, 3),
    record_realtime=(5.0, 1),
    record_size_s=300.0,
    scale_pairs=((25, 4.0, 1), (1000, 1.0, 1)),
    scale_big=(2500, 0.4),
    contact_pairs=((25, 4.0, 2), (1000, 1.0, 2)),
    contact_hosts=(200, 100, 5.0),
)

# the quick bench's runs, each as short and small as still runs it: 4 agent processes, on 2 hosts
# where the quick bench has more, a few ticks (every key of the quick bench's figures is there)
SMOKE = replace(
    QUICK,
    inproc_s=0.5,
    fleet=4,
    lockstep_ticks=25,
    realtime_s=0.5,
    realtime_fleets=(4,),
    host_counts=(2, 1),
    hosted=(4, 2),
    hall=(4, 2),
    world_steps=((25, 250, 5), (100, 1000, 5), (250, 2500, 5)),
    env_parallel=((25, 20), (1000, 3)),
    magent2_steps=2,
    peer_pairs=1,
    versus_magent2=((100, 2), (1000, 2)),
    versus_rware=((10, 3),),
    versus_vmas=((100, 2), (1000, 2)),
    record_inproc=(0.5, 1),
    record_realtime=(0.5, 1),
    record_size_s=2.0,
    scale_pairs=((25, 0.2, 1), (1000, 0.05, 1)),
    scale_big=(250, 0.1),
    contact_pairs=((25, 0.2, 1), (1000, 0.05, 1)),
    contact_hosts=(4, 2, 0.5),
)


def echo_floor(agents: int, ticks: int, period: float | None = None) -> dict | None:
    """The transport's floor on this machine, or None where the tool is not beside the repo."""
    if not ECHO.exists():
        return None
    env = None
    if period:
        env = {**os.environ, "PERIOD": str(period)}
    r = subprocess.run(
        [sys.executable, str(ECHO), "run", str(agents), str(ticks)],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    try:
        return json.loads(r.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        return None


def fleet_summary(*args: str, python: str | None = None, env: dict | None = None) -> dict:
    """One `fleet run` in a child process (of ``python``'s fleet: by default this one), with
    ``env`` added to its environment; its --json summary."""
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run(
            [
                python or sys.executable,
                "-m",
                "fleet",
                "run",
                "--json",
                "--no-progress",
                "--out",
                str(Path(d) / "run"),
                *args,
            ],
            capture_output=True,
            text=True,
            timeout=1800,
            cwd=d if python else None,  # (another fleet: not the one in this directory)
            env={**os.environ, **env} if env else None,
        )
        if r.returncode != 0:
            raise RuntimeError(f"fleet run {' '.join(args)} failed: {r.stderr.strip().splitlines()[-1:]}")
        return json.loads(r.stdout)


class BenchError(Exception):
    """A bench that cannot run as asked (one line for the user)."""


def baseline_of(python: str) -> dict:
    """Which fleet ``python`` runs ({"python", "version", "path"}); BenchError in one line if
    it is no interpreter with fleet installed."""
    try:
        r = subprocess.run(
            [
                python,
                "-c",
                "import fleet, fleet.cli.main, os; print(fleet.__version__); "
                "print(os.path.dirname(os.path.dirname(fleet.__file__)))",
            ],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=tempfile.gettempdir(),
        )
    except OSError as e:
        raise BenchError(f"--baseline {python}: cannot run it ({e.strerror or e})") from None
    lines = r.stdout.split()
    if r.returncode != 0 or len(lines) < 2:
        raise BenchError(
            f"--baseline {python}: not a Python with fleet installed "
            f"({(r.stderr.strip().splitlines() or ['no output'])[-1]})"
        )
    return {"python": python, "version": lines[0], "path": lines[1]}


def bench_inproc(seconds: float, record: bool = False, agents: int = 25, batch: str = "auto") -> dict:

    if agents != 25:  # at the paper's density
        scale = (agents / 25) ** 0.5
        with tempfile.TemporaryDirectory() as d:
            w = WorldConfig(
                width=float(round(1184 * scale)),
                height=float(round(761 * scale)),
                n_agents=agents,
                n_obstacles=10 * agents,
                seed=1,
            )
            s = run_inproc(
                RunSpec(world=w, duration=seconds, clock="lockstep", transport="inproc", out=Path(d) / "run"),
                progress=False,
                write_qtables=False,
                batch=batch,
            )
        return {"ticks": s["ticks"], "ticks_per_s": s["ticks_per_second"], "digest": s["digest"]}

    with tempfile.TemporaryDirectory() as d:
        s = run_inproc(
            RunSpec(
                world=WorldConfig(seed=1),
                duration=seconds,
                clock="lockstep",
                transport="inproc",
                out=Path(d) / "run",
            ),
            progress=False,
            write_qtables=False,
            record=record,
            batch=batch,
        )
    out = {"ticks": s["ticks"], "ticks_per_s": s["ticks_per_second"], "rss_mb": s["rss_mb"]["world"]}
    if record:
        out["recording_bytes"] = s["recording"]["bytes"]
    return out


def bench_record(z: dict, plan: Plan, say=print) -> dict | None:
    """What recording costs, in the same run, as medians of interleaved pairs (this machine's
    speed drifts by tens of percent over minutes, so only neighbouring runs compare): Zenoh
    lockstep ticks/s with --record over without (``z`` being one without), in-process the
    same, realtime deadline misses with the plan's fleet of agent processes (25) with and
    without, and the size of a 300 s recording of 25 agents (None without the record extra)."""

    try:
        import mcap  # noqa: F401 (lazy: an optional extra)
    except ImportError:
        return None
    base = (
        "--clock",
        "lockstep",
        "--agents",
        str(plan.fleet),
        "--duration",
        str(plan.lockstep_ticks / 125),
        "--seed",
        "1",
    )
    without, with_ = [z["ticks_per_second"]], []
    for k in range(plan.record_zenoh_runs):  # (quick: one with, beside ``z`` without)
        say(f"recording: zenoh lockstep with and without --record ({k + 1}) ...")
        with_.append(fleet_summary(*base, "--record")["ticks_per_second"])
        if k:
            without.append(fleet_summary(*base)["ticks_per_second"])
    z_ratios = [w / o for w, o in zip(with_, without)]
    secs, pairs = plan.record_inproc
    ip_without, ip_with = [], []
    for k in range(pairs):
        say(f"recording: in-process lockstep with and without --record ({k + 1}) ...")
        ip_without.append(bench_inproc(secs)["ticks_per_s"])
        ip_with.append(bench_inproc(secs, record=True)["ticks_per_s"])
    rt_secs, pairs = plan.record_realtime
    rt_without, rt_with = [], []
    for k in range(pairs):
        say(
            f"recording: realtime 125 Hz, {plan.fleet} agent processes, {rt_secs:g} s, without and with "
            f"--record ({k + 1}) ..."
        )
        rt_without.append(realtime(plan.fleet, rt_secs)["deadline_misses"])
        rt_with.append(realtime(plan.fleet, rt_secs, "--record")["deadline_misses"])
    say(f"recording: {plan.record_size_s:g} s of 25 agents ...")
    if (
        plan.quick
    ):  # the in-process recorder writes the same message kinds (fewer reports: one per checkpoint)
        size = {
            "source": "inproc lockstep",
            "bytes": bench_inproc(plan.record_size_s, record=True)["recording_bytes"],
        }
    else:
        s300 = fleet_summary(
            "--clock",
            "lockstep",
            "--agents",
            "25",
            "--duration",
            f"{plan.record_size_s:g}",
            "--seed",
            "1",
            "--record",
        )
        size = {"source": "zenoh lockstep (the monitor records)", "bytes": s300["recording"]["bytes"]}
    size["mb"] = round(size["bytes"] / 1e6, 2)
    return {
        "zenoh_lockstep_ticks_per_s": {
            "without": without,
            "with": with_,
            "ratio": round(statistics.median(z_ratios), 3),
        },
        "inproc_lockstep_ticks_per_s": {
            "without": ip_without,
            "with": ip_with,
            "ratio": round(statistics.median([w / o for w, o in zip(ip_with, ip_without)]), 3),
        },
        "realtime_25_misses": {
            "seconds": rt_secs,
            "ticks": int(rt_secs * 125),
            "without": rt_without,
            "with": rt_with,
        },
        "size_300s_25_agents": size,
    }


def bench_world(agents: int, obstacles: int, ticks: int) -> float:
    """Mean world step (sense + step) in ms at the paper's density: the area grows with agents."""

    scale = (agents / 25) ** 0.5
    w = World(
        WorldConfig(width=1184 * scale, height=761 * scale, n_agents=agents, n_obstacles=obstacles, seed=1)
    )
    acts = np.random.default_rng(0).integers(0, 3, size=(ticks, agents)).tolist()
    w.sense()
    w.step({})
    t0 = time.perf_counter()
    # not world/cycle.py: this times the world's sense + step alone, without a driver or a clock
    for k in range(ticks):
        s = w.sense()
        row = acts[k]
        w.step({aid: row[i % agents] for i, aid in enumerate(s.ids)})
    return round((time.perf_counter() - t0) / ticks * 1e3, 3)


def bench_scale(plan: Plan, inproc_25: float, say=print) -> dict:
    """Issue 16's figures, each beside its baseline in the same run: in-process lockstep with
    the batch learners over the scalar ones (medians of interleaved pairs, same digest), a
    10,000-agent world in process and on learner hosts, building 1,000 agents among 2,500
    obstacles at the default size, and how fast an impossible density is refused."""

    out: dict = {}
    for agents, secs, pairs in plan.scale_pairs:
        say(f"scale: in-process lockstep, {agents} agents, batch learners against scalar ({pairs} pairs) ...")
        on, off, same = [], [], True
        for _ in range(pairs):
            a, b = (
                bench_inproc(secs, agents=agents, batch="off"),
                bench_inproc(secs, agents=agents, batch="on"),
            )
            off.append(a["ticks_per_s"])
            on.append(b["ticks_per_s"])
            same = same and (agents == 25 or a["digest"] == b["digest"])
        out[f"inproc_{agents}"] = {
            "scalar": off,
            "batch": on,
            "ratio": round(statistics.median([x / y for x, y in zip(on, off)]), 3),
            **({"digest_equal": same} if agents != 25 else {}),
        }
    out["inproc_25"]["auto_ticks_per_s"] = inproc_25  # what --batch auto does at 25 (the run's first figure)
    say("scale: building 1,000 agents among 2,500 obstacles (1184x761), and an impossible density ...")
    t0 = time.perf_counter()
    World(WorldConfig(n_agents=1000, n_obstacles=2500, seed=1))
    out["build_1000_2500_s"] = round(time.perf_counter() - t0, 3)
    t0 = time.perf_counter()
    try:
        World(WorldConfig(n_agents=5000, seed=1))
    except ConfigError as e:
        out["refused"] = {"agents": 5000, "seconds": round(time.perf_counter() - t0, 3), "error": str(e)}
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "run", "--agents", "5000", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out["refused"]["cli_seconds"] = round(time.perf_counter() - t0, 3)
    out["refused"]["cli_exit"] = r.returncode
    big, big_s = plan.scale_big
    say(f"scale: in-process lockstep, {big} agents at the paper's density ...")
    s = fleet_summary(
        "--transport",
        "inproc",
        "--clock",
        "lockstep",
        *paper_density(big),
        "--duration",
        f"{big_s:g}",
        "--seed",
        "1",
    )
    out["inproc_big"] = {
        "agents": big,
        "ticks_per_s": s["ticks_per_second"],
        "world_rss_mb": s["rss_mb"]["world"],
        "wall_s": s["wall_seconds"],
    }
    if not plan.quick:
        say(f"scale: zenoh lockstep, {big} agents on 4 learner hosts ...")
        h = fleet_summary(
            "--clock",
            "lockstep",
            *paper_density(big),
            "--duration",
            "1",
            "--seed",
            "1",
            "--agents-per-process",
            str(big // 4),
            "--no-dashboard",
        )
        out["hosts_big"] = {
            "agents": big,
            "hosts": 4,
            "ticks_per_s": h["ticks_per_second"],
            "rss_mb": h["rss_mb"],
            "digest_equal": h["digest"] == s["digest"],
        }
        largest, tried = None, []
        for n in (1000, 1500, 2000, 3000):
            # on 2 learner hosts: at 2,000 agents, 2 hosts of 1,000 missed less than 4 of 500
            # (docs/performance.md)
            say(f"scale: largest realtime fleet on 2 learner hosts: trying {n} agents, 30 s ...")
            r = realtime(n, 30.0, *paper_density(n)[2:], "--agents-per-process", str(-(-n // 2)))
            tried.append({"agents": n, "hosts": 2, "miss_rate": r["miss_rate"]})
            if r["miss_rate"] > 0.01:
                break
            largest = n
        out["largest_realtime_on_hosts"] = {"agents": largest, "max_miss_rate": 0.01, "tried": tried}
    return out


def paper_density(agents: int) -> list[str]:
    """Options for a world of ``agents`` at the paper's density: 10 obstacles per agent, and
    the paper's 1184 x 761 area per 25 agents."""
    scale = (agents / 25) ** 0.5
    return [
        "--agents",
        str(agents),
        "--obstacles",
        str(10 * agents),
        "--size",
        f"{round(1184 * scale)}x{round(761 * scale)}",
    ]


#: The runs ``bench_baseline`` compares, this build against the baseline's: (name, label,
#: options, full seconds, quick seconds, pairs, quick pairs).
BASELINE_RUNS = (
    (
        "inproc_25",
        "in-process lockstep, 25 agents",
        ["--transport", "inproc", "--agents", "25"],
        60.0,
        10.0,
        7,
        2,
    ),
    (
        "inproc_1000",
        "in-process lockstep, 1,000 agents",
        ["--transport", "inproc", *paper_density(1000)],
        4.0,
        1.0,
        3,
        1,
    ),
    (
        "host_25",
        "lockstep, 25 agents on 1 learner host",
        ["--agents", "25", "--agents-per-process", "25", "--no-dashboard"],
        30.0,
        6.0,
        3,
        1,
    ),
)


def bench_baseline(python: str, quick: bool = False, say=print) -> dict:
    """This build beside another fleet (``python``: the interpreter of its install, e.g. a
    checkout of an earlier commit with its own venv), in interleaved pairs of the same lockstep
    runs (seed 1): in process with 25 and 1,000 agents, and 25 agents on one learner host.
    Each ratio is the median over the pairs of this build's ticks/s over the baseline's; the
    digests say whether both ran the same simulation."""

    out: dict = {"baseline": baseline_of(python)}
    for name, label, args, full_s, quick_s, pairs, quick_pairs in BASELINE_RUNS:
        secs, n = (quick_s, quick_pairs) if quick else (full_s, pairs)
        say(f"baseline: {name}, {n} interleaved pairs of {secs:g} s, the baseline first ...")
        base, this, same = [], [], True
        for _ in range(n):
            run = ["--clock", "lockstep", "--seed", "1", "--duration", str(secs), *args]
            b, t = fleet_summary(*run, python=python), fleet_summary(*run)
            base.append(b["ticks_per_second"])
            this.append(t["ticks_per_second"])
            same = same and b["digest"] == t["digest"]
        out[name] = {
            "label": label,
            "baseline": base,
            "this": this,
            "digest_equal": same,
            "ratio": round(statistics.median([x / y for x, y in zip(this, base)]), 3),
        }
    return out


def realtime(agents: int, seconds: float, *extra: str, env: dict | None = None) -> dict:
    s = fleet_summary(
        "--clock",
        "realtime",
        "--agents",
        str(agents),
        "--duration",
        str(seconds),
        "--seed",
        "1",
        *extra,
        env=env,
    )
    asked = s["decisions"] + s["deadline_misses"]
    out = {
        "agents": agents,
        "seconds": seconds,
        "deadline_misses": s["deadline_misses"],
        "miss_rate": round(s["deadline_misses"] / max(1, asked), 6),
        "latency_ms": s["latency_ms"],
        "ticks_per_s": s["ticks_per_second"],
        "rss_mb": s["rss_mb"],
        "acts_per_s": round(s["decisions"] / max(1e-9, s["wall_seconds"]), 1),
    }
    if s.get("bags"):  # a scenario's: what the carts delivered meanwhile
        out["bags_per_hour"] = s["bags"]["per_hour"]
    return out


def bench_hosts_2000(runs: int = 3, seconds: float = 60.0, say=print) -> dict:
    """Issue 33's realtime check: 2,000 agents at the paper's density on 2 learner hosts, 125 Hz,
    ``runs`` runs of ``seconds``; the world's scan compiled where the fast extra is installed
    (FLEET_KERNEL=on in the run's environment), else numpy. Met: at most 1% misses in every run."""
    compiled = compiled_forms.AVAILABLE
    out = []
    for k in range(runs):
        say(
            f"realtime 125 Hz, 2,000 agents on 2 learner hosts, {'compiled' if compiled else 'numpy'} scan, "
            f"run {k + 1} of {runs}, {seconds:g} s ..."
        )
        out.append(
            realtime(
                2000,
                seconds,
                *paper_density(2000)[2:],
                "--agents-per-process",
                "1000",
                env={"FLEET_KERNEL": "on"} if compiled else None,
            )
        )
    return {
        "agents": 2000,
        "hosts": 2,
        "seconds": seconds,
        "scan": "compiled" if compiled else "numpy",
        "runs": out,
        "max_miss_rate": 0.01,
        "met": all(r["miss_rate"] <= 0.01 for r in out),
    }


def bench_contact(plan: Plan, say=print) -> dict:
    """Contact physics' cost (issue 47): in process at the paper's density, the same lockstep
    run (seed 1) under ``--contact pass`` and ``block`` in interleaved pairs, the cost of block a
    tick (the median over pairs of pass's ticks/s over block's); and realtime at 125 Hz under
    block on learner hosts (the world's scan compiled where the fast extra is installed), its
    missed decisions against the 1% bound."""
    out: dict = {"pairs": []}
    for n, secs, pairs in plan.contact_pairs:
        say(f"contact: {n} agents in process, pass and block, {pairs} interleaved pairs of {secs:g} s ...")
        run = ["--transport", "inproc", "--clock", "lockstep", "--seed", "1", "--duration", str(secs)]
        run += paper_density(n)
        ps, bs, contacts = [], [], 0
        for _ in range(pairs):
            p = fleet_summary(*run, "--contact", "pass")
            b = fleet_summary(*run, "--contact", "block")
            ps.append(p["ticks_per_second"])
            bs.append(b["ticks_per_second"])
            contacts = b.get("contacts", 0)
        out["pairs"].append(
            {
                "agents": n,
                "seconds": secs,
                "pass_ticks_per_s": ps,
                "block_ticks_per_s": bs,
                "block_cost": round(statistics.median([x / y for x, y in zip(ps, bs)]), 3),
                "contacts": contacts,
            }
        )
    n, per, secs = plan.contact_hosts
    compiled = compiled_forms.AVAILABLE
    say(f"contact: realtime 125 Hz under block, {n} agents on {n // per} learner hosts, {secs:g} s ...")
    r = realtime(
        n,
        secs,
        *paper_density(n)[2:],
        "--agents-per-process",
        str(per),
        "--contact",
        "block",
        env={"FLEET_KERNEL": "on"} if compiled else None,
    )
    out["hosts_realtime"] = {
        **r,
        "hosts": n // per,
        "scan": "compiled" if compiled else "numpy",
        "max_miss_rate": 0.01,
        "met": r["miss_rate"] <= 0.01,
    }
    return out


def bench_hall_hosts(carts: int, per_host: int, seconds: float) -> dict:
    """The baggage hall's carts (goal-directed angle-distance learners) on learner hosts in
    realtime at 125 Hz, beside the paper's world with as many agents on as many hosts, run
    after it (issue 32: 100 carts, at most 1% of deadlines missed)."""
    hosts = ("--agents-per-process", str(per_host))
    hall = realtime(carts, seconds, "--scenario", "hall", "--goal", *hosts)
    paper = realtime(carts, seconds, *hosts)
    return {"carts": carts, "hosts": carts // per_host, "hall": hall, "paper_world": paper}


def run_bench(
    quick: bool = False,
    plot: Path | None = None,
    say=print,
    baseline: str | None = None,
    plan: Plan | None = None,
) -> dict:
    """Every figure (the module's docstring) at the sizes of ``plan`` (by default ``QUICK`` or
    ``FULL`` as ``quick`` says); with ``baseline`` (another fleet's Python), first this build beside
    that one (``bench_baseline``)."""
    plan = plan or (QUICK if quick else FULL)
    if plot is not None:
        check_output_file(Path(plot), "--plot")  # (before minutes of work, not after)
    res: dict = {"machine": machine_info()}
    if baseline is not None:
        res["versus_baseline"] = bench_baseline(baseline, plan.quick, say)
    say("in-process lockstep ...")
    res["inproc_lockstep"] = bench_inproc(plan.inproc_s)
    say("echo floor, lockstep ...")
    fleet, ticks = plan.fleet, plan.lockstep_ticks
    res["echo_lockstep"] = echo_floor(fleet, ticks)
    say(f"zenoh lockstep, {fleet} agent processes ...")
    z = fleet_summary(
        "--clock", "lockstep", "--agents", str(fleet), "--duration", str(ticks / 125), "--seed", "1"
    )
    floor = res["echo_lockstep"]["ticks_per_s"] if res["echo_lockstep"] else None
    res["zenoh_lockstep"] = {
        "agents": fleet,
        "ticks": z["ticks"],
        "ticks_per_s": z["ticks_per_second"],
        "ratio_to_inproc": round(z["ticks_per_second"] / res["inproc_lockstep"]["ticks_per_s"], 3),
        "ratio_to_echo": round(z["ticks_per_second"] / floor, 3) if floor else None,
        "latency_ms": z["latency_ms"],
        "rss_mb": z["rss_mb"],
        "busiest_key": "fleet/<run>/agent/*/act (into the world)",
        "busiest_key_msgs_per_s": round(z["decisions"] / max(1e-9, z["wall_seconds"]), 1),
    }
    rt_secs = plan.realtime_s
    res["realtime"] = []
    for n in plan.realtime_fleets:
        say(f"realtime 125 Hz, {n} agent processes, {rt_secs:g} s ...")
        res["realtime"].append(realtime(n, rt_secs))
        fl = echo_floor(n, int(rt_secs * 125), period=0.008)
        res["realtime"][-1]["echo_over_8ms_ticks"] = fl and fl.get("over_8ms")
        res["realtime"][-1]["echo_all_acts_ms_p99"] = fl and fl.get("p99")
    res["recording"] = bench_record(z, plan, say)
    if not plan.quick:
        largest = None
        for n in (25, 50, 75, 100, 150):
            say(f"largest realtime fleet: trying {n} agents ...")
            r = realtime(n, 20.0)
            if r["miss_rate"] > 0.01:
                break
            largest = n
        res["largest_realtime_fleet"] = {"agents": largest, "max_miss_rate": 0.01, "tried_up_to": n}
    # learner hosts: the same runs with many learners per process, one message per host per tick
    res["hosts_lockstep"] = []
    for hosts in plan.host_counts:
        say(f"zenoh lockstep, {fleet} agents on {hosts} learner host(s) ...")
        zh = fleet_summary(
            "--clock",
            "lockstep",
            "--agents",
            str(fleet),
            "--duration",
            str(ticks / 125),
            "--seed",
            "1",
            "--agents-per-process",
            str(fleet // hosts),
        )
        res["hosts_lockstep"].append(
            {
                "agents": fleet,
                "hosts": hosts,
                "ticks_per_s": zh["ticks_per_second"],
                "ratio_to_echo": round(zh["ticks_per_second"] / floor, 3) if floor else None,
                "digest_equal": zh["digest"] == z["digest"],
            }
        )
    big, per = plan.hosted
    say(
        f"realtime 125 Hz, {big} agents at the paper's density on {big // per} learner hosts, "
        f"{rt_secs:g} s ..."
    )
    hosted = realtime(big, rt_secs, *paper_density(big)[2:], "--agents-per-process", str(per))
    hosted["hosts"] = big // per
    res["hosts_realtime"] = hosted
    if not plan.quick:
        res["hosts_realtime_2000"] = bench_hosts_2000(3, rt_secs, say)
    carts, per_host = plan.hall
    say(
        f"realtime 125 Hz, the baggage hall's {carts} carts on {carts // per_host} learner hosts, beside the "
        f"paper's world, {rt_secs:g} s each ..."
    )
    res["hall_hosts_realtime"] = bench_hall_hosts(carts, per_host, rt_secs)
    res["contact"] = bench_contact(plan, say)
    res["world_step_ms"] = []
    for a, o, steps in plan.world_steps:
        say(f"world step, {a} agents, {o} obstacles ...")
        res["world_step_ms"].append({"agents": a, "obstacles": o, "step_ms": bench_world(a, o, steps)})
    say("fleet.env ParallelEnv, 25 and 1,000 agents, random actions, beside MAgent2 (interleaved) ...")
    res["env_parallel"] = [r for r in (bench_env(n, steps) for n, steps in plan.env_parallel) if r]
    res["magent2"] = bench_magent2(steps=plan.magent2_steps)
    pairs = plan.peer_pairs
    if res["env_parallel"] and res["magent2"]:  # step alone on both sides, the same agent counts, interleaved
        res["env_vs_magent2_fair"] = [
            v for n, steps in plan.versus_magent2 if (v := env_versus_magent2(n, pairs, steps))
        ]
        one = next((v for v in res["env_vs_magent2_fair"] if 500 < v["agents"] < 2000), None)
        res["env_vs_magent2"] = one and one["ratio"]
        # the same with the compiled scan (the fast extra; none without it)
        res["env_vs_magent2_compiled"] = [
            v for n, steps in plan.versus_magent2 if (v := env_versus_magent2(n, pairs, steps, compiled=True))
        ]
        # the array APIs: fleet.env's step_arrays against MAgent2's engine, numpy and compiled
        res["env_arrays_vs_magent2_engine"] = []
        for n, steps in plan.versus_magent2:
            for c in (False, True):
                v = env_versus_magent2(n, pairs, steps, compiled=c, arrays=True)
                if v:
                    res["env_arrays_vs_magent2_engine"].append({**v, "compiled": c})
    say("fleet.env beside RWARE (the multi-robot warehouse), 10 and 100 robots (interleaved) ...")
    res["env_vs_rware"] = [
        v for n, steps in plan.versus_rware if (v := env_versus(bench_rware, n, pairs, steps))
    ]
    say(
        "fleet.env beside VMAS (navigation, teams of 4 in a batch, CPU), 100, 1,000 and 10,000 agents "
        "(interleaved) ..."
    )
    res["env_vs_vmas"] = [
        v for n, steps in plan.versus_vmas if (v := env_versus(bench_vmas, n, pairs, steps))
    ]
    res["scale"] = bench_scale(plan, res["inproc_lockstep"]["ticks_per_s"], say)
    if res.get("hosts_lockstep"):
        one = res["hosts_lockstep"][-1]
        one["ratio_to_inproc"] = round(one["ticks_per_s"] / res["inproc_lockstep"]["ticks_per_s"], 3)
    res["rss_mb"] = res["zenoh_lockstep"]["rss_mb"]
    if plot is not None:
        plot_step_times(res["world_step_ms"], plot)
    return res
