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
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from agent.learner import LearnerConfig
from monitor.stats import summarize
from world.config import WorldConfig
from world.errors import ConfigError
from world.spec import RunSpec

EXPERIMENTS = ("border", "area", "approaches")
RANDOM = 1.0

#: The paper's durations (simulated seconds) and the --quick ones.
DURATION = {"border": 600.0, "area": 300.0, "approaches": 300.0}
QUICK = {"border": 60.0, "area": 30.0, "approaches": 30.0}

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
    else:
        raise ConfigError(f"experiment must be one of {', '.join(EXPERIMENTS)} or all, got {experiment!r}")
    return out


def _slug(text: str) -> str:
    return text.replace(" ", "-").replace(".", "_")


def _job(job: dict) -> dict:
    """One run (in a worker process). Returns its summary and its per-second series."""
    from cli.inproc import run_inproc

    cond: Condition = job["condition"]
    spec = RunSpec(
        world=WorldConfig(**{**cond.world, "seed": job["seed"]}),
        learner=LearnerConfig(**cond.learner),
        run=f"{cond.experiment}-{_slug(cond.name)}-s{job['seed']}"[:64],
        duration=job["duration"], clock="lockstep", transport=job["transport"], out=Path(job["out"]),
    )
    if job["transport"] == "zenoh":
        from cli.fleet import run_fleet

        summary = run_fleet(spec, progress=False)
    else:
        summary = run_inproc(spec, progress=False, write_qtables=False)
    with open(Path(job["out"]) / "series.csv", newline="") as f:
        series = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    return {"experiment": cond.experiment, "condition": cond.name, "seed": job["seed"], "summary": summary,
            "series": series}


def _memory_job(job: dict) -> dict:
    """A short Zenoh fleet, for the memory of every process (the paper's Fig. 11)."""
    from cli.fleet import run_fleet

    cond: Condition = job["condition"]
    spec = RunSpec(world=WorldConfig(**{**cond.world, "seed": 1}), learner=LearnerConfig(**cond.learner),
                   run=f"mem-{_slug(cond.name)}", duration=job["duration"], clock="lockstep", transport="zenoh",
                   out=Path(job["out"]))
    s = run_fleet(spec, progress=False)
    return {"condition": cond.name, "rss_mb": s["rss_mb"], "processes": s["processes"]}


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
                    jobs: int = 1, transport: str = "inproc", quick: bool = False, memory: bool = True) -> dict:
    """Run the named experiments; write every file; return the measured figures."""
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
                             "out": str(out / "runs" / name / _slug(cond.name) / f"seed-{seed}")})
    for w in work:
        if Path(w["out"]).exists():
            import shutil

            shutil.rmtree(w["out"])  # a rerun of the same experiment replaces its runs
    results: list[dict] = []
    bar = Bar(len(work), "experiments")
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_job, w): w for w in work}
        for fut in as_completed(futures):
            r = fut.result()
            results.append(r)
            bar.step(f"{r['experiment']}: {r['condition']} seed {r['seed']}")
    memory_rows = []
    if memory and "approaches" in names:
        d = min(30.0, duration if duration is not None else (QUICK if quick else DURATION)["approaches"])
        for cond in conditions("approaches")[:2]:
            mo = out / "runs" / "approaches" / "memory" / _slug(cond.name)
            if mo.exists():
                import shutil

                shutil.rmtree(mo)
            memory_rows.append(_memory_job({"condition": cond, "duration": d, "out": str(mo)}))
    wall = time.monotonic() - t0
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    _write_runs(out, results)
    figures = figures_of(results, memory_rows)
    figures["meta"] = {"repeats": repeats, "transport": transport, "quick": quick, "jobs": jobs,
                       "wall_seconds": round(wall, 1),
                       "durations": {n: (duration if duration is not None else (QUICK if quick else DURATION)[n])
                                     for n in names}}
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json.dumps(figures, indent=2) + "\n")
    from cli.report import write_plots, write_report

    plots = write_plots(out, figures, curves)
    write_report(out, figures, plots)
    return figures


RUN_COLUMNS = ("collisions", "collision_events", "leaves", "distance", "collisions_per_distance", "decisions",
               "mean_reward", "ticks", "wall_seconds")


def _write_runs(out: Path, results: list[dict]) -> None:
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("experiment", "condition", "seed", *RUN_COLUMNS, "rss_world_mb", "rss_agent_max_mb"))
        for r in results:
            s = r["summary"]
            w.writerow((r["experiment"], r["condition"], r["seed"], *(s[c] for c in RUN_COLUMNS),
                        s["rss_mb"]["world"], s["rss_mb"]["agent_max"]))


def _by(results: list[dict], experiment: str, condition: str) -> list[dict]:
    return [r for r in results if r["experiment"] == experiment and r["condition"] == condition]


def _stat(results: list[dict], experiment: str, condition: str, key: str) -> dict:
    return summarize([float(r["summary"][key]) for r in _by(results, experiment, condition)])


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
        area: dict = {"collisions": {}, "random_collisions": {}, "increase_pct": {}, "random_increase_pct": {}}
        for pct, _, _ in AREAS:
            area["collisions"][pct] = _stat(results, "area", pct, "collisions")
            area["random_collisions"][pct] = _stat(results, "area", f"{pct} random", "collisions")
        for key, inc in (("collisions", "increase_pct"), ("random_collisions", "random_increase_pct")):
            base = area[key]["100"]["mean"]
            for pct in ("55", "23.4"):
                m = area[key][pct]["mean"]
                area[inc][pct] = round(100.0 * (m - base) / base, 1) if base else None
        fig["area"] = area
    if "approaches" in have:
        ap = {}
        for name in ("angle-distance", "cardinal", "cardinal geometric", "random"):
            ap[name] = _stat(results, "approaches", name, "collisions_per_distance")
        ap["last_minute"] = {name: summarize([_last_minute_cpd(r) for r in _by(results, "approaches", name)])
                             for name in ("angle-distance", "cardinal", "cardinal geometric", "random")}
        ap["wait_share"] = {name: summarize([_wait_share(r) for r in _by(results, "approaches", name)])
                            for name in ("angle-distance", "cardinal", "cardinal geometric", "random")}
        ap["memory"] = {m["condition"]: m["rss_mb"] for m in memory_rows}
        inproc_rss = [r["summary"]["rss_mb"]["world"] for r in results if r["experiment"] == "approaches"]
        ap["inproc_rss_mb_max"] = max(inproc_rss) if inproc_rss else None
        fig["approaches"] = ap
    return fig


def _wait_share(r: dict, agents: int = 20, wait_ticks: int = 10) -> float:
    """Share of decisions that were Wait, from decisions per agent-tick: an agent decides every
    tick except during a Wait, which takes ``wait_ticks`` ticks for one decision, so
    agent-ticks = decisions * (1 + (wait_ticks - 1) * share)."""
    s = r["summary"]
    if not s["decisions"]:
        return 0.0
    return max(0.0, (s["ticks"] * agents / s["decisions"] - 1) / (wait_ticks - 1))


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


def report_only(names: list[str], out: Path) -> dict:
    """Rebuild figures, series, plots and report.md from the runs already in ``out``."""
    results = load_results(out, names)
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    old = json.loads((out / "figures.json").read_text()) if (out / "figures.json").exists() else {}
    memory_rows = [{"condition": k, "rss_mb": v} for k, v in (old.get("approaches", {}).get("memory") or {}).items()]
    _write_runs(out, results)
    figures = figures_of(results, memory_rows)
    figures["meta"] = old.get("meta", {})
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json.dumps(figures, indent=2) + "\n")
    from cli.report import write_plots, write_report

    write_report(out, figures, write_plots(out, figures, curves))
    return figures
