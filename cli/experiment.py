"""`fleet experiment border|area|approaches|all`: the paper's section 4, repeated and compared.

Every condition runs ``repeats`` full runs with seeds 1..R (the same seeds for every
condition, so comparisons are paired), in lockstep (deterministic; the tick rate still sets
simulated time), spread over ``jobs`` worker processes. Each experiment adds a random-policy
baseline (exploration 1.0); the approaches experiment also runs the cardinal approach with the
geometric look-ahead and measures every process's memory in a Zenoh fleet. Outputs go to
``out``: runs.csv (one row per run), series_<experiment>.csv (mean curves), each run's
directory, PNG plots and report.md (cli/report.py).
"""

from __future__ import annotations

import csv
import json
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from fleet.monitor.stats import summarize
from fleet.runtime import json_text
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

EXPERIMENTS = ("border", "area", "approaches", "sensitivity")
#: Beyond the paper (its section 5.1: cli/congestion.py); not part of ``all``.
BEYOND = ("congestion",)
RANDOM = 1.0

#: The paper's durations (simulated seconds) and the --quick ones.
DURATION = {"border": 600.0, "area": 300.0, "approaches": 300.0, "sensitivity": 300.0, "congestion": 300.0}
QUICK = {"border": 60.0, "area": 30.0, "approaches": 30.0, "sensitivity": 30.0, "congestion": 30.0}

#: The Wait duration that "1250 milliseconds" at 125 ticks per second would be (section 3.1
#: says both 10 ticks and 1250 ms: docs/paper.md, interpretation 13).
WAIT_TICKS_1250_MS = 156

#: The sensitivity experiment: each literal reading the code offers, against the default, on
#: the approaches experiment's set-up. name -> (world changes, learner changes, touches the
#: random policy too).
READINGS = {
    "surface": ({"distance": "surface"}, {}, True),
    "ties turn-left": ({}, {"ties": "turn-left"}, False),
    "respawn keep": ({"respawn_heading": "keep"}, {}, True),
}

#: The second and third learners (issue 14) beside the paper's SARSA, on both approaches.
OTHER_LEARNERS = ("q-learning", "expected-sarsa")

#: The approaches whose every process's memory a Zenoh fleet measures.
MEMORY_CONDITIONS = ("angle-distance", "cardinal", "angle-distance q-learning")

#: Table 2, with the middle row read as 884x561 (docs/paper.md, interpretation 17).
AREAS = (("100", 1184, 761), ("55", 884, 561), ("23.4", 584, 361))


@dataclass(frozen=True)
class Condition:
    experiment: str
    name: str
    world: dict = field(default_factory=dict)
    learner: dict = field(default_factory=dict)


def conditions(experiment: str) -> list[Condition]:
    """The runs of one experiment, as the paper describes them (section 4)."""
    out = []
    if experiment == "border":
        # 25 agents, 250 obstacles, Wait disabled (a time-based benchmark), with and without border
        base = {"n_agents": 25, "n_obstacles": 250, "wait_enabled": False}
        for border in (True, False):
            tag = "border" if border else "no-border"
            out.append(Condition("border", tag, {**base, "border": border}, {"wait_enabled": False}))
            out.append(Condition("border", f"{tag} random", {**base, "border": border},
                                 {"wait_enabled": False, "exploration": RANDOM}))
    elif experiment == "area":
        # 25 agents, 250 obstacles "as in the previous experiment" (Wait disabled: section 5
        # says the agents "could only turn left or right or keep going straight")
        base = {"n_agents": 25, "n_obstacles": 250, "wait_enabled": False}
        for pct, w, h in AREAS:
            out.append(Condition("area", pct, {**base, "width": float(w), "height": float(h)}, {"wait_enabled": False}))
            out.append(Condition("area", f"{pct} random", {**base, "width": float(w), "height": float(h)},
                                 {"wait_enabled": False, "exploration": RANDOM}))
    elif experiment == "approaches":
        # 20 agents, 200 obstacles, Wait enabled, default size
        base = {"n_agents": 20, "n_obstacles": 200, "wait_enabled": True}
        out.append(Condition("approaches", "angle-distance", base, {"approach": "angle-distance"}))
        out.append(Condition("approaches", "cardinal", base, {"approach": "cardinal"}))
        out.append(Condition("approaches", "cardinal geometric", base, {"approach": "cardinal", "lookahead": "geometric"}))
        # with r = 1 the policy never reads Q: one random fleet serves both approaches
        out.append(Condition("approaches", "random", base, {"approach": "angle-distance", "exploration": RANDOM}))
        # the paper's other Wait duration: 1250 ms at 125 Hz
        long_wait = {**base, "wait_ticks": WAIT_TICKS_1250_MS}
        tag = f"wait-{WAIT_TICKS_1250_MS}"
        out.append(Condition("approaches", f"angle-distance {tag}", long_wait, {"approach": "angle-distance"}))
        out.append(Condition("approaches", f"cardinal {tag}", long_wait, {"approach": "cardinal"}))
        out.append(Condition("approaches", f"random {tag}", long_wait, {"approach": "angle-distance",
                                                                        "exploration": RANDOM}))
        # other learners on the same worlds (the random policy is every learner's: r = 1 never reads Q)
        for lr in OTHER_LEARNERS:
            for approach in ("angle-distance", "cardinal"):
                out.append(Condition("approaches", f"{approach} {lr}", base, {"approach": approach, "learner": lr}))
    elif experiment == "sensitivity":
        # the approaches experiment's set-up; its default conditions are the reference (the same
        # runs: run_experiments runs a configuration once, whichever experiments list it)
        base = {"n_agents": 20, "n_obstacles": 200, "wait_enabled": True}
        policies = (("angle-distance", {"approach": "angle-distance"}), ("cardinal", {"approach": "cardinal"}),
                    ("random", {"approach": "angle-distance", "exploration": RANDOM}))
        for name, learner in policies:
            out.append(Condition("sensitivity", name, base, learner))
        for reading, (world, learner_changes, touches_random) in READINGS.items():
            for name, learner in policies:
                if name == "random" and not touches_random:
                    continue  # r = 1 never reads Q: ties cannot change a random policy
                out.append(Condition("sensitivity", f"{name} {reading}", {**base, **world}, {**learner, **learner_changes}))
    elif experiment == "congestion":
        from fleet.cli.congestion import conditions as congestion_conditions

        out = congestion_conditions()
    else:
        raise ConfigError(f"experiment must be one of {', '.join(EXPERIMENTS + BEYOND)} or all, got {experiment!r}")
    return out


def _slug(text: str) -> str:
    return text.replace(" ", "-").replace(".", "_")


def _job(job: dict) -> dict:
    """One run, wherever it runs (a local worker process, a Dask worker on another machine): in
    a directory of its own there, returned whole (its summary, its per-second series and its
    files, with that directory's path replaced by ``job["out"]``), for the sweep's process to
    write. Nothing is written where it is run but a temporary directory."""
    import tempfile

    from fleet.cli.executors import where
    from fleet.cli.inproc import run_inproc

    cond: Condition = job["condition"]
    with tempfile.TemporaryDirectory(prefix="fleet-run-") as d:
        tmp = Path(d) / "run"
        spec = RunSpec(
            world=WorldConfig(**{**cond.world, "seed": job["seed"]}),
            learner=LearnerConfig(**cond.learner),
            run=re.sub(r"[^A-Za-z0-9_-]", "_", f"{cond.experiment}-{_slug(cond.name)}-s{job['seed']}")[:64],
            duration=job["duration"], clock="lockstep", transport=job["transport"], out=tmp,
        )
        if job["transport"] == "zenoh":
            from fleet.cli.fleet import run_fleet

            summary = run_fleet(spec, progress=False, record=job.get("record", False))
        else:
            summary = run_inproc(spec, progress=False, write_qtables=False, record=job.get("record", False))
        with open(tmp / "series.csv", newline="") as f:
            series = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        files = {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(tmp.rglob("*")) if p.is_file()}
    old, new = json.dumps(str(tmp))[1:-1].encode(), json.dumps(str(job["out"]))[1:-1].encode()
    files = {k: (v.replace(old, new) if k.endswith((".json", ".csv", ".md")) else v) for k, v in files.items()}
    summary = json.loads(json_text(summary).encode().replace(old, new))
    from fleet import __version__

    return {"experiment": cond.experiment, "condition": cond.name, "seed": job["seed"], "summary": summary,
            "series": series, "files": files, "ran_on": where(), "fleet": __version__}


def _memory_job(job: dict) -> dict:
    """A short Zenoh fleet, for the memory of every process (the paper's Fig. 11)."""
    from fleet.cli.fleet import run_fleet

    cond: Condition = job["condition"]
    spec = RunSpec(world=WorldConfig(**{**cond.world, "seed": 1}), learner=LearnerConfig(**cond.learner),
                   run=f"mem-{_slug(cond.name)}", duration=job["duration"], clock="lockstep", transport="zenoh",
                   out=Path(job["out"]))
    s = run_fleet(spec, progress=False)
    return {"condition": cond.name, "rss_mb": s["rss_mb"], "processes": s["processes"]}


def _config_key(w: dict) -> str:
    """What defines a run's outcome: equal keys, equal runs (a run is a pure function of it)."""
    c: Condition = w["condition"]
    return json.dumps([c.world, c.learner, w["seed"], w["duration"], w["transport"], w.get("record", False)],
                      sort_keys=True)


def run_hash(w: dict) -> str:
    """The name a run's result is stored under: a hash of its configuration and of the fleet
    version that ran it (another version may give other figures, so its results are not reused)."""
    import hashlib

    from fleet import __version__

    return hashlib.sha256(f"{__version__}\n{_config_key(w)}".encode()).hexdigest()[:24]


class ResultStore:
    """One JSON file per finished run, ``<dir>/<run hash>.json``, written whole or not at all
    (after the run's files): what a sweep or an experiment started again does not run again."""

    def __init__(self, directory: Path) -> None:
        self.dir = Path(directory)

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def load(self, key: str) -> dict | None:
        try:
            r = json.loads(self.path(key).read_text())
        except (OSError, ValueError):
            return None  # missing, or unreadable (then it runs again)
        return r if isinstance(r, dict) and r.get("key") == key and "summary" in r and "series" in r else None

    def save(self, key: str, result: dict) -> None:
        from fleet.runtime import atomic_write

        keep = {k: v for k, v in result.items() if k != "files"}
        atomic_write(self.path(key), (json_text({**keep, "key": key}) + "\n").encode())

    def drop(self, key: str) -> None:
        try:
            self.path(key).unlink()
        except FileNotFoundError:
            pass


def _write_files(out: Path, files: dict[str, bytes]) -> None:
    from fleet.runtime import atomic_write

    for rel, data in files.items():
        atomic_write(out / rel, data)


def run_work(work: list[dict], jobs: int = 1, label: str = "experiments", executor=None,
             store: ResultStore | None = None, resume: bool = False) -> tuple[list[dict], dict]:
    """Run every job of ``work`` on ``executor`` (default: ``jobs`` local processes), with a
    progress bar; returns one result per job and the counts (runs run, resumed, retried). Each
    finished run's files are written to its ``out`` and its result to ``store`` at once. With
    ``resume``, a run whose result is stored (and whose directory is there) is not run again;
    without, the runs' old directories and results are replaced. A configuration listed by
    several experiments (the sensitivity experiment's reference conditions are the approaches
    experiment's) runs once, and its run directory is copied to the other places."""
    import shutil

    from fleet.cli.executors import LocalExecutor

    executor = executor or LocalExecutor(jobs)
    first: dict[str, dict] = {}
    copies: list[tuple[dict, dict]] = []
    for w in work:
        k = run_hash(w)
        if k in first:
            copies.append((w, first[k]))
        else:
            first[k] = w
    results: dict[str, dict] = {}
    todo: dict[str, dict] = {}
    for k, w in first.items():
        old = store.load(k) if (store is not None and resume) else None
        if old is not None and (Path(w["out"]) / "summary.json").exists():
            results[k] = old
            continue
        if Path(w["out"]).exists():
            shutil.rmtree(w["out"])  # a rerun replaces its runs
        if store is not None:
            store.drop(k)
        todo[k] = w
    if results:
        sys.stderr.write(f"{label}: {len(results)} of {len(first)} runs already done (resumed), "
                         f"{len(todo)} to run\n")
    bar = Bar(len(todo), label)

    from fleet import __version__
    from fleet.wire.errors import RunError

    def done(k: str, r: dict) -> None:
        if k in results:  # (an executor hands a key over once; a store's write is idempotent anyway)
            return
        if r.get("fleet") != __version__:  # another version's figures are not this one's
            raise RunError(f"the worker at {r.get('ran_on')} runs fleet {r.get('fleet')}, this is {__version__}: "
                           "install the same version on every machine")
        _write_files(Path(todo[k]["out"]), r.get("files", {}))
        r = {key: v for key, v in r.items() if key != "files"}
        if store is not None:
            store.save(k, r)
        results[k] = r
        bar.step(f"{r['experiment']}: {r['condition']} seed {r['seed']}")

    if todo:
        executor.run(_job, todo, done)
    out = [results[k] for k in first]
    for w, orig in copies:
        if Path(w["out"]).exists():
            shutil.rmtree(w["out"])
        shutil.copytree(orig["out"], w["out"])
        cond: Condition = w["condition"]
        out.append({**results[run_hash(orig)], "experiment": cond.experiment, "condition": cond.name})
    return out, {"runs": len(first), "ran": len(todo), "resumed": len(first) - len(todo),
                 "retried": getattr(executor, "retried", 0), "executor": executor.name}


class Bar:
    """A progress bar on stderr (one rewritten line on a terminal, a line per run otherwise)."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label, self.done = total, label, 0
        self.t0 = time.monotonic()
        self.tty = sys.stderr.isatty()

    def step(self, what: str) -> None:
        self.done += 1
        el = time.monotonic() - self.t0
        eta = el / self.done * (self.total - self.done)
        n = 30
        fill = int(n * self.done / self.total)
        line = (f"{self.label} [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} "
                f"{el:5.0f}s elapsed, ~{eta:4.0f}s left  {what}")
        sys.stderr.write(("\r\x1b[2K" + line) if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def run_experiments(names: list[str], out: Path, repeats: int = 10, duration: float | None = None,
                    jobs: int = 1, transport: str = "inproc", quick: bool = False, memory: bool = True,
                    record: bool = False, executor=None, resume: bool = False) -> dict:
    """Run the named experiments on ``executor`` (default: ``jobs`` local processes); write
    every file; return the measured figures. ``resume`` keeps the runs an earlier, interrupted
    call finished (``out``/results/), and runs only the others."""
    if repeats < 1:
        raise ConfigError(f"repeats must be at least 1, got {repeats}")
    if jobs < 1:
        raise ConfigError(f"jobs must be at least 1, got {jobs}")
    if duration is not None and not duration > 0:
        raise ConfigError(f"duration must be positive, got {duration}")
    if transport not in ("inproc", "zenoh"):
        raise ConfigError(f"transport must be inproc or zenoh, got {transport!r}")
    out.mkdir(parents=True, exist_ok=True)
    work = []
    for name in names:
        d = duration if duration is not None else (QUICK if quick else DURATION)[name]
        for cond in conditions(name):
            for seed in range(1, repeats + 1):
                work.append({"condition": cond, "seed": seed, "duration": d, "transport": transport,
                             "out": str(out / "runs" / name / _slug(cond.name) / f"seed-{seed}"), "record": record})
    t0 = time.monotonic()
    results, counts = run_work(work, jobs, executor=executor, store=ResultStore(out / "results"), resume=resume)
    if names == ["congestion"]:
        return _congestion_files(out, results, {"repeats": repeats, "jobs": jobs, "quick": quick,
                                                "wall_seconds": round(time.monotonic() - t0, 1), **counts,
                                                "duration": duration if duration is not None else
                                                (QUICK if quick else DURATION)["congestion"]})
    memory_rows = []
    if memory and "approaches" in names:
        d = min(30.0, duration if duration is not None else (QUICK if quick else DURATION)["approaches"])
        # both approaches, and a second learner (it too is an onboard process)
        for cond in (c for c in conditions("approaches") if c.name in MEMORY_CONDITIONS):
            mo = out / "runs" / "approaches" / "memory" / _slug(cond.name)
            if mo.exists():
                import shutil

                shutil.rmtree(mo)
            memory_rows.append(_memory_job({"condition": cond, "duration": d, "out": str(mo)}))
    diagnostics = None
    if "approaches" in names:  # a minute of scans (or the approaches' duration, if shorter)
        d = duration if duration is not None else (QUICK if quick else DURATION)["approaches"]
        diagnostics = lookahead_diagnostics(seconds=min(60.0, d))
    wall = time.monotonic() - t0
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    _write_runs(out, results)
    figures = figures_of(results, memory_rows)
    if diagnostics:
        figures["diagnostics"] = diagnostics
    figures["meta"] = {"repeats": repeats, "transport": transport, "quick": quick, "jobs": jobs,
                       "wall_seconds": round(wall, 1), **counts,
                       "durations": {n: (duration if duration is not None else (QUICK if quick else DURATION)[n])
                                     for n in names}}
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")
    from fleet.cli.report import write_plots, write_report

    plots = write_plots(out, figures, curves)
    write_report(out, figures, plots)
    return figures


RUN_COLUMNS = ("collisions", "collision_events", "leaves", "distance", "collisions_per_distance", "decisions",
               "mean_reward", "negative_rewards", "collisions_per_agent_second", "ticks", "wall_seconds")


def _write_runs(out: Path, results: list[dict]) -> None:
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("experiment", "condition", "seed", *RUN_COLUMNS, "rss_world_mb", "rss_agent_max_mb", "digest"))
        for r in results:
            s = r["summary"]
            w.writerow((r["experiment"], r["condition"], r["seed"], *(s.get(c) for c in RUN_COLUMNS),
                        s["rss_mb"]["world"], s["rss_mb"]["agent_max"], s.get("digest")))


def _by(results: list[dict], experiment: str, condition: str) -> list[dict]:
    return [r for r in results if r["experiment"] == experiment and r["condition"] == condition]


def _stat(results: list[dict], experiment: str, condition: str, key: str) -> dict:
    return summarize([float(r["summary"][key]) for r in _by(results, experiment, condition)])


#: The approaches experiment's conditions, in the order the report lists them.
APPROACH_CONDITIONS = ("angle-distance", "cardinal", "cardinal geometric", "random",
                       f"angle-distance wait-{WAIT_TICKS_1250_MS}", f"cardinal wait-{WAIT_TICKS_1250_MS}",
                       f"random wait-{WAIT_TICKS_1250_MS}",
                       *(f"{a} {lr}" for lr in OTHER_LEARNERS for a in ("angle-distance", "cardinal")))


def _paired(results: list[dict], exp_a: str, cond_a: str, exp_b: str, cond_b: str, value) -> dict:
    """Per-seed ``value(run_a, run_b)`` over the seeds both conditions ran, summarised: a paired
    comparison (conditions run on the same seeds, so the same worlds where they share a size)."""
    b = {r["seed"]: r for r in _by(results, exp_b, cond_b)}
    return summarize([value(r, b[r["seed"]]) for r in _by(results, exp_a, cond_a) if r["seed"] in b])


def _ratio(key: str):
    def f(a: dict, b: dict) -> float:
        den = float(b["summary"][key])
        return float(a["summary"][key]) / den if den else 0.0
    return f


def figures_of(results: list[dict], memory_rows: list[dict]) -> dict:
    """The measured figures, keyed as `fleet experiment --json` prints them."""
    fig: dict = {}
    have = {r["experiment"] for r in results}
    if "border" in have:
        fig["border"] = {
            "leaves_with_border": _stat(results, "border", "border", "leaves"),
            "leaves_without_border": _stat(results, "border", "no-border", "leaves"),
            "random_leaves_with_border": _stat(results, "border", "border random", "leaves"),
            "random_leaves_without_border": _stat(results, "border", "no-border random", "leaves"),
            "collisions_per_distance_with_border": _stat(results, "border", "border", "collisions_per_distance"),
            "last_minute_with_border": summarize([_last_minute_cpd(r) for r in _by(results, "border", "border")]),
        }
    if "area" in have:
        area: dict = {"collisions": {}, "random_collisions": {}, "negative_rewards": {}, "increase_pct": {},
                      "random_increase_pct": {}, "negative_rewards_increase_pct": {}, "increase_ratio": {},
                      "negative_rewards_increase_ratio": {}}
        for pct, _, _ in AREAS:
            area["collisions"][pct] = _stat(results, "area", pct, "collisions")
            area["random_collisions"][pct] = _stat(results, "area", f"{pct} random", "collisions")
            area["negative_rewards"][pct] = _stat(results, "area", pct, "negative_rewards")
        for key, inc in (("collisions", "increase_pct"), ("random_collisions", "random_increase_pct"),
                         ("negative_rewards", "negative_rewards_increase_pct")):
            base = area[key]["100"]["mean"]
            for pct in ("55", "23.4"):
                m = area[key][pct]["mean"]
                area[inc][pct] = round(100.0 * (m - base) / base, 1) if base else None
        # per seed, the collisions at each size over those at the next larger one (seed k's
        # worlds at every size draw the same streams), with their 95% intervals
        for key, out_key in (("collisions", "increase_ratio"), ("negative_rewards", "negative_rewards_increase_ratio")):
            area[out_key] = {"55/100": _paired(results, "area", "55", "area", "100", _ratio(key)),
                             "23.4/55": _paired(results, "area", "23.4", "area", "55", _ratio(key)),
                             "23.4/100": _paired(results, "area", "23.4", "area", "100", _ratio(key))}
        fig["area"] = area
    if "approaches" in have:
        names = [n for n in APPROACH_CONDITIONS if _by(results, "approaches", n)]
        ap: dict = {"order": names}
        for name in names:
            ap[name] = _stat(results, "approaches", name, "collisions_per_distance")
        ap["last_minute"] = {n: summarize([_last_minute_cpd(r) for r in _by(results, "approaches", n)]) for n in names}
        ap["wait_share"] = {n: summarize([_wait_share(r) for r in _by(results, "approaches", n)]) for n in names}
        ap["negative_rewards"] = {n: _stat(results, "approaches", n, "negative_rewards") for n in names}
        ap["collisions"] = {n: _stat(results, "approaches", n, "collisions") for n in names}
        ap["collisions_per_agent_second"] = {n: _stat(results, "approaches", n, "collisions_per_agent_second")
                                             for n in names}
        ap["distance"] = {n: _stat(results, "approaches", n, "distance") for n in names}
        # learned over random, per seed (the same worlds): the paper's claim that learning helps
        ap["ratio_to_random"] = {}
        for n in names:
            ref = f"random wait-{WAIT_TICKS_1250_MS}" if n.endswith(f"wait-{WAIT_TICKS_1250_MS}") else "random"
            if not n.startswith("random"):
                ap["ratio_to_random"][n] = _paired(results, "approaches", n, "approaches", ref,
                                                   _ratio("collisions_per_distance"))
        # the other learners over SARSA, per seed (the same worlds, the same approach)
        ap["ratio_to_sarsa"] = {n: _paired(results, "approaches", n, "approaches", n.rsplit(" ", 1)[0],
                                           _ratio("collisions_per_distance"))
                                for n in names if n.rsplit(" ", 1)[-1] in OTHER_LEARNERS}
        ap["memory"] = {m["condition"]: m["rss_mb"] for m in memory_rows}
        inproc_rss = [r["summary"]["rss_mb"]["world"] for r in results if r["experiment"] == "approaches"]
        ap["inproc_rss_mb_max"] = max(inproc_rss) if inproc_rss else None
        fig["approaches"] = ap
    if "sensitivity" in have:
        sens: dict = {}
        for name in ("angle-distance", "cardinal", "random"):
            row = {"default": _stat(results, "sensitivity", name, "collisions_per_distance"),
                   "default leaves": _stat(results, "sensitivity", name, "leaves")}
            for reading in READINGS:
                cond = f"{name} {reading}"
                if not _by(results, "sensitivity", cond):
                    continue
                row[reading] = _stat(results, "sensitivity", cond, "collisions_per_distance")
                row[f"{reading} leaves"] = _stat(results, "sensitivity", cond, "leaves")
                row[f"{reading} change_pct"] = _paired(
                    results, "sensitivity", cond, "sensitivity", name,
                    lambda a, b: 100.0 * (_ratio("collisions_per_distance")(a, b) - 1.0))
                if name != "random":
                    ref = f"random {reading}" if READINGS[reading][2] else "random"
                    row[f"{reading} ratio_to_random"] = _paired(results, "sensitivity", cond, "sensitivity", ref,
                                                                _ratio("collisions_per_distance"))
            if name != "random":
                row["default ratio_to_random"] = _paired(results, "sensitivity", name, "sensitivity", "random",
                                                         _ratio("collisions_per_distance"))
            sens[name] = row
        fig["sensitivity"] = sens
    return fig


def lookahead_diagnostics(seed: int = 1, seconds: float = 60.0, distance: str = "centre") -> dict:
    """How much each look-ahead lets a learner tell its actions apart, measured on the scans
    of a random-policy fleet with the approaches experiment's set-up: over the decision steps
    that see something, the share at which every action predicts the same next state, the share
    at which every action predicts the same reward, and the mean spread (best minus worst) of
    the predicted rewards. An encoder under which most steps predict alike gives SARSA little
    to learn from."""
    import random as _random

    from fleet.agent.encoders import Motion, make_encoder
    from fleet.wire.actions import ACTIONS
    from fleet.world.sim import World

    cfg = WorldConfig(n_agents=20, n_obstacles=200, seed=seed, distance=distance)
    world = World(cfg)
    motion = Motion(cfg.speed, cfg.turn_deg)
    encoders = {"angle-distance": make_encoder("angle-distance", cfg.sensor_range),
                "cardinal": make_encoder("cardinal", lookahead="paper"),
                "cardinal geometric": make_encoder("cardinal", lookahead="geometric")}
    same_state = dict.fromkeys(encoders, 0)
    same_reward = dict.fromkeys(encoders, 0)
    spread = dict.fromkeys(encoders, 0.0)
    steps = 0
    rng = _random.Random(seed)
    for _ in range(int(seconds * cfg.tick_rate)):
        sensing = world.sense()
        for b, d in zip(sensing.bearings, sensing.distances):
            if not any(x < cfg.sensor_range for x in d):
                continue
            steps += 1
            for name, enc in encoders.items():
                obs = enc.observe(b, d)
                preds = [enc.lookahead(obs, a, motion) for a in ACTIONS]
                same_state[name] += len({enc.state(p) for p in preds}) == 1
                rewards = [enc.reward(p) for p in preds]
                same_reward[name] += len(set(rewards)) == 1
                spread[name] += max(rewards) - min(rewards)
        world.step({aid: rng.choice(ACTIONS) for aid in sensing.ids})
    return {"steps": steps, "distance": distance, "seconds": seconds, "seed": seed,
            "same_state": {k: v / steps for k, v in same_state.items()} if steps else {},
            "same_reward": {k: v / steps for k, v in same_reward.items()} if steps else {},
            "reward_spread": {k: v / steps for k, v in spread.items()} if steps else {}}


def _condition(experiment: str, name: str) -> Condition | None:
    return next((c for c in conditions(experiment) if c.name == name), None)


def _wait_share(r: dict) -> float:
    """Share of decisions that were Wait, from decisions per agent-tick: an agent decides every
    tick except during a Wait, which takes ``wait_ticks`` ticks for one decision, so
    agent-ticks = decisions * (1 + (wait_ticks - 1) * share)."""
    s = r["summary"]
    cond = _condition(r["experiment"], r["condition"])
    wait_ticks = (cond.world if cond else {}).get("wait_ticks", 10)
    if not s["decisions"] or wait_ticks < 2:
        return 0.0
    return max(0.0, (s["ticks"] * s["agents"] / s["decisions"] - 1) / (wait_ticks - 1))


def _last_minute_cpd(r: dict) -> float:
    """Collisions per pixel over a run's last simulated minute (what the agents have learned)."""
    seg = r["series"][-60:]
    dist = sum(x["distance"] for x in seg)
    return sum(x["collisions"] for x in seg) / dist if dist else 0.0


def _write_series(out: Path, results: list[dict]) -> dict:
    """Mean curves per condition: cumulative leaves per second, collisions per distance per minute."""
    curves: dict = {}
    for exp in sorted({r["experiment"] for r in results}):
        rows = []
        conds = sorted({r["condition"] for r in results if r["experiment"] == exp})
        curves[exp] = {}
        for cond in conds:
            runs = _by(results, exp, cond)
            n_sec = min(len(r["series"]) for r in runs)
            cum = [summarize([r["series"][s]["cum_leaves"] for r in runs]) for s in range(n_sec)]
            minutes = []
            for m in range(max(1, n_sec // 60)):
                per = []
                for r in runs:
                    seg = r["series"][m * 60:(m + 1) * 60]
                    dist = sum(x["distance"] for x in seg)
                    per.append(sum(x["collisions"] for x in seg) / dist if dist else 0.0)
                minutes.append(summarize(per))
            curves[exp][cond] = {"cum_leaves": cum, "cpd_per_minute": minutes}
            for s, st in enumerate(cum):
                rows.append((cond, "cum_leaves", s + 1, st["mean"], st["lo"], st["hi"]))
            for m, st in enumerate(minutes):
                rows.append((cond, "collisions_per_distance_per_minute", m + 1, st["mean"], st["lo"], st["hi"]))
        with open(out / f"series_{exp}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(("condition", "series", "index", "mean", "ci95_lo", "ci95_hi"))
            w.writerows(rows)
    return curves


def load_results(out: Path, names: list[str]) -> list[dict]:
    """The results of an earlier `fleet experiment` from its run directories."""
    results = []
    for name in names:
        for cond in conditions(name):
            base = out / "runs" / name / _slug(cond.name)
            for d in sorted(base.glob("seed-*")):
                try:
                    summary = json.loads((d / "summary.json").read_text())
                    with open(d / "series.csv", newline="") as f:
                        series = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
                except (OSError, ValueError) as e:
                    raise ConfigError(f"cannot read the run in {d}: {e}") from None
                results.append({"experiment": name, "condition": cond.name, "seed": int(d.name.split("-")[1]),
                                "summary": summary, "series": series})
    if not results:
        raise ConfigError(f"no experiment runs under {out / 'runs'}: run the experiment first")
    return results


def _congestion_files(out: Path, results: list[dict], meta: dict) -> dict:
    """The congestion experiment's runs.csv, figures.json, plots and report.md."""
    from fleet.cli.congestion import congestion_figures, findings, write_plots, write_report

    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    _write_runs(out, results)
    figures = congestion_figures(results)
    figures["findings"] = findings(figures)
    figures["meta"] = meta
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")
    write_report(out, figures, write_plots(out, figures))
    return figures


def report_only(names: list[str], out: Path) -> dict:
    """Rebuild figures, series, plots and report.md from the runs already in ``out``."""
    results = load_results(out, names)
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    if names == ["congestion"]:
        old = json.loads((out / "figures.json").read_text()) if (out / "figures.json").exists() else {}
        return _congestion_files(out, results, old.get("meta", {}))
    old = json.loads((out / "figures.json").read_text()) if (out / "figures.json").exists() else {}
    memory_rows = [{"condition": k, "rss_mb": v} for k, v in (old.get("approaches", {}).get("memory") or {}).items()]
    _write_runs(out, results)
    figures = figures_of(results, memory_rows)
    if old.get("diagnostics"):
        figures["diagnostics"] = old["diagnostics"]
    figures["meta"] = old.get("meta", {})
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")
    from fleet.cli.report import write_plots, write_report

    write_report(out, figures, write_plots(out, figures, curves))
    return figures


def replay_rows(results_dir: Path, per_experiment: int | None = None, jobs: int = 1,
                work_dir: Path | None = None) -> list[dict]:
    """Run again the committed runs of ``results_dir`` (its runs.csv and, for each experiment,
    the duration figures.json states) and compare each digest with the row's: a list of
    {experiment, condition, seed, digest (committed), replayed, match}. ``per_experiment``:
    only that many runs of each experiment (the first rows), else every run."""
    import tempfile

    figures = json.loads((results_dir / "figures.json").read_text())
    meta = figures.get("meta", {})
    durations = meta.get("durations") or {"congestion": meta.get("duration")}
    with open(results_dir / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    picked, seen = [], {}
    for row in rows:
        exp = row["experiment"]
        if per_experiment is not None and seen.get(exp, 0) >= per_experiment:
            continue
        if _condition(exp, row["condition"]) is None:
            raise ConfigError(f"{results_dir / 'runs.csv'}: no condition {row['condition']!r} in the {exp} experiment")
        seen[exp] = seen.get(exp, 0) + 1
        picked.append(row)
    base = Path(work_dir or tempfile.mkdtemp(prefix="fleet-replay-"))
    work = [{"condition": _condition(r["experiment"], r["condition"]), "seed": int(r["seed"]),
             "duration": float(durations[r["experiment"]]), "transport": "inproc",
             "out": str(base / f"{k:04d}")} for k, r in enumerate(picked)]
    results, _ = run_work(work, jobs, label="replay")
    by = {(r["experiment"], r["condition"], r["seed"]): r["summary"]["digest"] for r in results}
    out = []
    for r in picked:
        got = by[(r["experiment"], r["condition"], int(r["seed"]))]
        out.append({"experiment": r["experiment"], "condition": r["condition"], "seed": int(r["seed"]),
                    "digest": r["digest"], "replayed": got, "match": got == r["digest"]})
    return out
