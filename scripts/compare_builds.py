"""One timing helper for two builds, so that both sides of a comparison are timed alike.

    pip install --no-deps --target /tmp/old-build /path/to/an/older/checkout
    for i in 1 2 3; do for b in /tmp/old-build ""; do
        python scripts/compare_builds.py "$b" inproc25
    done; done

argv[1]: a --target directory holding another build of fleet (imported instead of the
installed, editable one), or '' for the installed build; argv[2]: inproc25 (in-process
lockstep ticks/s, 25 agents, 60 s), inproc1000 (1,000 agents at the paper's density, 4 s) or
world10k (the world's sense + step in ms at 10,000 agents, 20 ticks), worldN (the same at N
agents among 10 N obstacles: the best of 5 runs of 300 ticks up to 100 agents, fewer above, as
world25, world1000), env1000 or env10000
(fleet.env's PettingZoo step at 968 or 10,368 agents, the bench's ``bench_env``; add
``-compiled`` for the compiled scan, env1000-compiled). Prints one JSON line;
run the two builds alternately (interleaved pairs) and compare the ratios."""

import json
import pathlib
import sys
import tempfile

if sys.argv[1]:
    sys.meta_path = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()]
    sys.path.insert(0, sys.argv[1])

try:
    from fleet.run.inproc import run_inproc
except ImportError:
    from fleet.cli.inproc import run_inproc
import fleet
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

what = sys.argv[2]
t = pathlib.Path(tempfile.mkdtemp())
if what in ("inproc25", "inproc1000"):
    if what == "inproc25":
        w, secs = WorldConfig(seed=1), 60.0
    else:
        s = (1000 / 25) ** 0.5
        w, secs = (
            WorldConfig(
                seed=1,
                n_agents=1000,
                n_obstacles=10000,
                width=float(round(1184 * s)),
                height=float(round(761 * s)),
            ),
            4.0,
        )
    r = run_inproc(
        RunSpec(world=w, duration=secs, clock="lockstep", transport="inproc", out=t / "r"), progress=False
    )
    cpu = r.get(
        "cpu_seconds"
    )  # (the run's own CPU time: less swayed by a busy neighbour than the wall clock)
    print(
        json.dumps(
            {
                "build": fleet.__version__,
                "what": what,
                "ticks_per_s": r["ticks_per_second"],
                "ticks_per_cpu_s": round(r["ticks"] / cpu, 1) if cpu else None,
                "digest": r["digest"][:12],
            }
        )
    )
elif what.startswith("env"):  # the bench's own fleet.env step (lab.peers.bench_env)
    from fleet.lab.peers import bench_env

    n, _, mode = what[3:].partition("-")
    r = bench_env(int(n), 300 if int(n) < 5000 else 40, compiled=mode == "compiled")
    print(json.dumps({"build": fleet.__version__, "what": what, "agent_steps_per_s": r["agent_steps_per_s"]}))
else:  # the bench's own world step (the same function in both builds)
    try:
        from fleet.lab.bench import bench_world
    except ImportError:
        from fleet.cli.bench import bench_world
    if what == "world10k":
        ms = bench_world(10000, 100000, 20)
    else:  # worldN: N agents among 10 N obstacles, the best of five runs (a small fleet's step is short)
        n = int(what[5:])
        ms = min(bench_world(n, 10 * n, max(20, 300 * 100 // max(n, 100))) for _ in range(5))
    print(json.dumps({"build": fleet.__version__, "what": what, "step_ms": ms, "from": fleet.__file__}))
