"""`fleet experiment border|area|approaches|all`: the paper's section 4, repeated and compared.

Every condition runs ``repeats`` full runs with seeds 1..R (the same seeds for every
condition, so comparisons are paired), in lockstep (deterministic; the tick rate still sets
simulated time), spread over ``jobs`` worker processes. Each experiment adds a random-policy
baseline (exploration 1.0); the approaches experiment also runs the cardinal approach with the
geometric look-ahead and measures every process's memory in a Zenoh fleet. Outputs go to
``out``: runs.csv (one row per run), series_<experiment>.csv (mean curves), each run's
directory, PNG plots and report.md (lab/report.py).
"""

from __future__ import annotations

import csv
import json
import random as _random
import shutil
import time
from pathlib import Path

from fleet.lab import congestion
from fleet.lab.conditions import (
    AREAS,
    DURATION,
    MEMORY_CONDITIONS,
    MOVERS,
    OTHER_LEARNERS,
    QUICK,
    WAIT_TICKS_1250_MS,
    condition_of,
    conditions,
    slug,
)
from fleet.lab.report import write_plots, write_report
from fleet.lab.runs import ResultStore, memory_job, run_work, write_runs
from fleet.monitor.stats import paired, summarize
from fleet.rules import make_encoder
from fleet.rules.lookahead import Motion
from fleet.runtime import json_text
from fleet.wire.actions import ACTIONS
from fleet.wire.errors import ConfigError
from fleet.wire.world_config import WorldConfig
from fleet.world.sim import World

__all__ = [
    "APPROACH_CONDITIONS",
    "figures_of",
    "inproc_memory",
    "load_results",
    "lookahead_diagnostics",
    "report_only",
    "run_experiments",
]


def run_experiments(
    names: list[str],
    out: Path,
    repeats: int = 10,
    duration: float | None = None,
    jobs: int = 1,
    transport: str = "inproc",
    quick: bool = False,
    memory: bool = True,
    record: bool = False,
    executor=None,
    resume: bool = False,
) -> dict:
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
                work.append(
                    {
                        "condition": cond,
                        "seed": seed,
                        "duration": d,
                        "transport": transport,
                        "out": str(out / "runs" / name / slug(cond.name) / f"seed-{seed}"),
                        "record": record,
                    }
                )
    t0 = time.monotonic()
    results, counts = run_work(
        work, jobs, executor=executor, store=ResultStore(out / "results"), resume=resume
    )
    if names == ["congestion"]:
        return _congestion_files(
            out,
            results,
            {
                "repeats": repeats,
                "jobs": jobs,
                "quick": quick,
                "wall_seconds": round(time.monotonic() - t0, 1),
                **counts,
                "duration": duration
                if duration is not None
                else (QUICK if quick else DURATION)["congestion"],
            },
        )
    memory_rows, inproc_rss = [], None
    if memory and "approaches" in names:
        d = min(30.0, duration if duration is not None else (QUICK if quick else DURATION)["approaches"])
        # both approaches, and a second learner (it too is an onboard process)
        for cond in (c for c in conditions("approaches") if c.name in MEMORY_CONDITIONS):
            mo = out / "runs" / "approaches" / "memory" / slug(cond.name)
            if mo.exists():
                shutil.rmtree(mo)
            memory_rows.append(memory_job({"condition": cond, "duration": d, "out": str(mo)}))
        # the whole simulator in one fresh process (an experiment's workers run many runs each:
        # their peak RSS is the most any of those runs needed, not one run's)
        inproc_rss = inproc_memory(d)
    diagnostics = None
    if "approaches" in names:  # a minute of scans (or the approaches' duration, if shorter)
        d = duration if duration is not None else (QUICK if quick else DURATION)["approaches"]
        diagnostics = lookahead_diagnostics(seconds=min(60.0, d))
    wall = time.monotonic() - t0
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    write_runs(out, results)
    figures = figures_of(results, memory_rows, inproc_rss)
    if diagnostics:
        figures["diagnostics"] = diagnostics
    figures["meta"] = {
        "repeats": repeats,
        "transport": transport,
        "quick": quick,
        "jobs": jobs,
        "wall_seconds": round(wall, 1),
        **counts,
        "without_split": _without_split(results),
        "durations": {
            n: (duration if duration is not None else (QUICK if quick else DURATION)[n]) for n in names
        },
    }
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")

    plots = write_plots(out, figures, curves)
    write_report(out, figures, plots)
    return figures


def _by(results: list[dict], experiment: str, condition: str) -> list[dict]:
    return [r for r in results if r["experiment"] == experiment and r["condition"] == condition]


def _stat(results: list[dict], experiment: str, condition: str, key: str) -> dict:
    return summarize([float(r["summary"][key]) for r in _by(results, experiment, condition)])


#: The approaches experiment's conditions, in the order the report lists them.
APPROACH_CONDITIONS = (
    "angle-distance",
    "cardinal",
    "cardinal geometric",
    "random",
    f"angle-distance wait-{WAIT_TICKS_1250_MS}",
    f"cardinal wait-{WAIT_TICKS_1250_MS}",
    f"random wait-{WAIT_TICKS_1250_MS}",
    *(f"{a} {lr}" for lr in OTHER_LEARNERS for a in ("angle-distance", "cardinal")),
)


def _paired(results: list[dict], exp_a: str, cond_a: str, exp_b: str, cond_b: str, value) -> dict:
    """Per-seed ``value(run_a, run_b)`` over the seeds both conditions ran, summarised: a paired
    comparison (conditions run on the same seeds, so the same worlds where they share a size)."""
    return paired(_by_seed(results, exp_a, cond_a), _by_seed(results, exp_b, cond_b), value)


def _by_seed(results: list[dict], experiment: str, condition: str) -> dict:
    """A condition's runs by seed."""
    return {r["seed"]: r for r in _by(results, experiment, condition)}


def _ratio(key: str):
    def f(a: dict, b: dict) -> float:
        den = float(b["summary"][key])
        return float(a["summary"][key]) / den if den else 0.0

    return f


def figures_of(results: list[dict], memory_rows: list[dict], inproc_rss: float | None = None) -> dict:
    """The measured figures, keyed as `fleet experiment --json` prints them; ``inproc_rss``: the
    whole simulator's peak RSS in one fresh process (``inproc_memory``)."""
    fig: dict = {}
    have = {r["experiment"] for r in results}
    if "border" in have:
        fig["border"] = {
            "leaves_with_border": _stat(results, "border", "border", "leaves"),
            "leaves_without_border": _stat(results, "border", "no-border", "leaves"),
            "random_leaves_with_border": _stat(results, "border", "border random", "leaves"),
            "random_leaves_without_border": _stat(results, "border", "no-border random", "leaves"),
            "collisions_per_distance_with_border": _stat(
                results, "border", "border", "collisions_per_distance"
            ),
            "last_minute_with_border": summarize(
                [_last_minute_cpd(r) for r in _by(results, "border", "border")]
            ),
            "agent_share": {
                c: _agent_share(results, "border", c)
                for c in ("border", "no-border", "border random", "no-border random")
            },
        }
    if "area" in have:
        area: dict = {
            "collisions": {},
            "random_collisions": {},
            "negative_rewards": {},
            "increase_pct": {},
            "random_increase_pct": {},
            "negative_rewards_increase_pct": {},
            "increase_ratio": {},
            "negative_rewards_increase_ratio": {},
        }
        for pct, _, _ in AREAS:
            area["collisions"][pct] = _stat(results, "area", pct, "collisions")
            area["random_collisions"][pct] = _stat(results, "area", f"{pct} random", "collisions")
            area["negative_rewards"][pct] = _stat(results, "area", pct, "negative_rewards")
        for key, inc in (
            ("collisions", "increase_pct"),
            ("random_collisions", "random_increase_pct"),
            ("negative_rewards", "negative_rewards_increase_pct"),
        ):
            base = area[key]["100"]["mean"]
            for pct in ("55", "23.4"):
                m = area[key][pct]["mean"]
                area[inc][pct] = round(100.0 * (m - base) / base, 1) if base else None
        # per seed, the collisions at each size over those at the next larger one (seed k's
        # worlds at every size draw the same streams), with their 95% intervals
        for key, out_key in (
            ("collisions", "increase_ratio"),
            ("negative_rewards", "negative_rewards_increase_ratio"),
        ):
            area[out_key] = {
                "55/100": _paired(results, "area", "55", "area", "100", _ratio(key)),
                "23.4/55": _paired(results, "area", "23.4", "area", "55", _ratio(key)),
                "23.4/100": _paired(results, "area", "23.4", "area", "100", _ratio(key)),
            }
        # with Wait (its own conditions; absent from a run of the experiment made before them)
        if _by(results, "area", "100 wait"):
            wait: dict = {
                "collisions": {},
                "random_collisions": {},
                "increase_pct": {},
                "random_increase_pct": {},
            }
            for pct, _, _ in AREAS:
                wait["collisions"][pct] = _stat(results, "area", f"{pct} wait", "collisions")
                wait["random_collisions"][pct] = _stat(results, "area", f"{pct} wait random", "collisions")
            for key, inc in (("collisions", "increase_pct"), ("random_collisions", "random_increase_pct")):
                base = wait[key]["100"]["mean"]
                for pct in ("55", "23.4"):
                    m = wait[key][pct]["mean"]
                    wait[inc][pct] = round(100.0 * (m - base) / base, 1) if base else None
            wait["increase_ratio"] = {
                "55/100": _paired(results, "area", "55 wait", "area", "100 wait", _ratio("collisions")),
                "23.4/100": _paired(results, "area", "23.4 wait", "area", "100 wait", _ratio("collisions")),
            }
            area["wait"] = wait
        if _by(results, "area", "100 ties"):
            area["ties"] = {}
            for suffix in (" ties", " wait ties"):
                c = {pct: _stat(results, "area", f"{pct}{suffix}", "collisions") for pct, _, _ in AREAS}
                base = c["100"]["mean"]
                area["ties"][suffix.strip()] = {
                    "collisions": c,
                    "increase_pct": {
                        p: round(100.0 * (c[p]["mean"] - base) / base, 1) if base else None
                        for p in ("55", "23.4")
                    },
                }
        # the collision steps' causes at each area: the share with only agents that close (what
        # coordination between agents can remove; the rest had a static obstacle that close)
        area["agent_share"] = {}
        for suffix in ("", " random", " wait", " wait random", " ties", " wait ties"):
            for pct, _, _ in AREAS:
                share = _agent_share(results, "area", f"{pct}{suffix}")
                if share is not None:
                    area["agent_share"][f"{pct}{suffix}"] = share
        fig["area"] = area
    if "approaches" in have:
        names = [n for n in APPROACH_CONDITIONS if _by(results, "approaches", n)]
        ap: dict = {"order": names}
        for name in names:
            ap[name] = _stat(results, "approaches", name, "collisions_per_distance")
        ap["last_minute"] = {
            n: summarize([_last_minute_cpd(r) for r in _by(results, "approaches", n)]) for n in names
        }
        ap["wait_share"] = {
            n: summarize([_wait_share(r) for r in _by(results, "approaches", n)]) for n in names
        }
        ap["negative_rewards"] = {n: _stat(results, "approaches", n, "negative_rewards") for n in names}
        ap["collisions"] = {n: _stat(results, "approaches", n, "collisions") for n in names}
        ap["collisions_per_agent_second"] = {
            n: _stat(results, "approaches", n, "collisions_per_agent_second") for n in names
        }
        ap["distance"] = {n: _stat(results, "approaches", n, "distance") for n in names}
        ap["agent_share"] = {n: _agent_share(results, "approaches", n) for n in names}
        # learned over random, per seed (the same worlds): the paper's claim that learning helps
        ap["ratio_to_random"] = {}
        for n in names:
            ref = (
                f"random wait-{WAIT_TICKS_1250_MS}" if n.endswith(f"wait-{WAIT_TICKS_1250_MS}") else "random"
            )
            if not n.startswith("random"):
                ap["ratio_to_random"][n] = _paired(
                    results, "approaches", n, "approaches", ref, _ratio("collisions_per_distance")
                )
        # the other learners over SARSA, per seed (the same worlds, the same approach)
        ap["ratio_to_sarsa"] = {
            n: _paired(
                results, "approaches", n, "approaches", n.rsplit(" ", 1)[0], _ratio("collisions_per_distance")
            )
            for n in names
            if n.rsplit(" ", 1)[-1] in OTHER_LEARNERS
        }
        ap["memory"] = {m["condition"]: m["rss_mb"] for m in memory_rows}
        ap["inproc_rss_mb"] = inproc_rss
        fig["approaches"] = ap
    if "sensitivity" in have:
        sens: dict = {}
        for name in ("angle-distance", "cardinal", "random"):
            row = {
                "default": _stat(results, "sensitivity", name, "collisions_per_distance"),
                "default leaves": _stat(results, "sensitivity", name, "leaves"),
                "default agent_share": _agent_share(results, "sensitivity", name),
            }
            for reading in MOVERS:
                cond = f"{name} {reading}"
                if not _by(results, "sensitivity", cond):
                    continue
                row[reading] = _stat(results, "sensitivity", cond, "collisions_per_distance")
                row[f"{reading} leaves"] = _stat(results, "sensitivity", cond, "leaves")
                row[f"{reading} agent_share"] = _agent_share(results, "sensitivity", cond)
                row[f"{reading} change_pct"] = _paired(
                    results,
                    "sensitivity",
                    cond,
                    "sensitivity",
                    name,
                    lambda a, b: 100.0 * (_ratio("collisions_per_distance")(a, b) - 1.0),
                )
                if name != "random":
                    ref = f"random {reading}" if MOVERS[reading][2] else "random"
                    row[f"{reading} ratio_to_random"] = _paired(
                        results, "sensitivity", cond, "sensitivity", ref, _ratio("collisions_per_distance")
                    )
            if name != "random":
                row["default ratio_to_random"] = _paired(
                    results, "sensitivity", name, "sensitivity", "random", _ratio("collisions_per_distance")
                )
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

    cfg = WorldConfig(n_agents=20, n_obstacles=200, seed=seed, distance=distance)
    world = World(cfg)
    motion = Motion(cfg.speed, cfg.turn_deg)
    encoders = {
        "angle-distance": make_encoder("angle-distance", cfg.sensor_range),
        "cardinal": make_encoder("cardinal", lookahead="paper"),
        "cardinal geometric": make_encoder("cardinal", lookahead="geometric"),
    }
    same_state = dict.fromkeys(encoders, 0)
    same_reward = dict.fromkeys(encoders, 0)
    spread = dict.fromkeys(encoders, 0.0)
    steps = 0
    rng = _random.Random(seed)
    # not world/cycle.py: no learner decides here; every encoder reads the same scans, random moves
    for _ in range(int(seconds * cfg.tick_rate)):
        sensing = world.sense()
        for b, d in zip(sensing.bearings, sensing.distances):
            if not any(x < cfg.sensor_range for x in d):
                continue
            steps += 1
            for name, enc in encoders.items():
                preds = [enc.transition(b, d, a, motion) for a in ACTIONS]
                same_state[name] += len({s1 for _, s1, _ in preds}) == 1
                rewards = [r for _, _, r in preds]
                same_reward[name] += len(set(rewards)) == 1
                spread[name] += max(rewards) - min(rewards)
        world.step({aid: rng.choice(ACTIONS) for aid in sensing.ids})
    return {
        "steps": steps,
        "distance": distance,
        "seconds": seconds,
        "seed": seed,
        "same_state": {k: v / steps for k, v in same_state.items()} if steps else {},
        "same_reward": {k: v / steps for k, v in same_reward.items()} if steps else {},
        "reward_spread": {k: v / steps for k, v in spread.items()} if steps else {},
    }


def _wait_share(r: dict) -> float:
    """Share of decisions that were Wait, from decisions per agent-tick: an agent decides every
    tick except during a Wait, which takes ``wait_ticks`` ticks for one decision, so
    agent-ticks = decisions * (1 + (wait_ticks - 1) * share)."""
    s = r["summary"]
    cond = condition_of(r["experiment"], r["condition"])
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
                    seg = r["series"][m * 60 : (m + 1) * 60]
                    dist = sum(x["distance"] for x in seg)
                    per.append(sum(x["collisions"] for x in seg) / dist if dist else 0.0)
                minutes.append(summarize(per))
            curves[exp][cond] = {"cum_leaves": cum, "cpd_per_minute": minutes}
            for s, st in enumerate(cum):
                rows.append((cond, "cum_leaves", s + 1, st["mean"], st["lo"], st["hi"]))
            for m, st in enumerate(minutes):
                rows.append(
                    (cond, "collisions_per_distance_per_minute", m + 1, st["mean"], st["lo"], st["hi"])
                )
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
            base = out / "runs" / name / slug(cond.name)
            for d in sorted(base.glob("seed-*")):
                try:
                    summary = json.loads((d / "summary.json").read_text())
                    with open(d / "series.csv", newline="") as f:
                        series = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
                except (OSError, ValueError, RecursionError) as e:
                    raise ConfigError(
                        f"cannot read the run in {d}: {type(e).__name__}: {str(e)[:200]}"
                    ) from None
                if not isinstance(summary, dict):
                    raise ConfigError(f"cannot read the run in {d}: its summary.json is not a run's summary")
                results.append(
                    {
                        "experiment": name,
                        "condition": cond.name,
                        "seed": int(d.name.split("-")[1]),
                        "summary": summary,
                        "series": series,
                    }
                )
    if not results:
        raise ConfigError(f"no experiment runs under {out / 'runs'}: run the experiment first")
    return results


def _congestion_files(out: Path, results: list[dict], meta: dict) -> dict:
    """The congestion experiment's runs.csv, figures.json, plots and report.md."""
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    write_runs(out, results)
    figures = congestion.congestion_figures(results)
    figures["findings"] = congestion.findings(figures)
    figures["meta"] = meta
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")
    congestion.write_report(out, figures, congestion.write_plots(out, figures))
    return figures


def report_only(names: list[str], out: Path) -> dict:
    """Rebuild figures, series, plots and report.md from the runs already in ``out``."""
    results = load_results(out, names)
    results.sort(key=lambda r: (r["experiment"], r["condition"], r["seed"]))
    if names == ["congestion"]:
        old = json.loads((out / "figures.json").read_text()) if (out / "figures.json").exists() else {}
        return _congestion_files(out, results, old.get("meta", {}))
    old = json.loads((out / "figures.json").read_text()) if (out / "figures.json").exists() else {}
    memory_rows = [
        {"condition": k, "rss_mb": v} for k, v in (old.get("approaches", {}).get("memory") or {}).items()
    ]
    write_runs(out, results)
    figures = figures_of(results, memory_rows, old.get("approaches", {}).get("inproc_rss_mb"))
    if old.get("diagnostics"):
        figures["diagnostics"] = old["diagnostics"]
    figures["meta"] = {**old.get("meta", {}), "without_split": _without_split(results)}
    curves = _write_series(out, results)
    (out / "figures.json").write_text(json_text(figures, indent=2) + "\n")

    write_report(out, figures, write_plots(out, figures, curves))
    return figures


def _without_split(results: list[dict]) -> int:
    """How many runs' summaries lack the split of collisions by cause (an older version's)."""
    return sum(1 for r in results if "obstacle_collisions" not in r["summary"])


def _agent_share(results: list[dict], experiment: str, condition: str) -> dict | None:
    """The share of a condition's collision steps with only agents that close (no static
    obstacle within the collision distance), per run, summarised; None without the split."""
    runs = [r for r in _by(results, experiment, condition) if "agent_collisions" in r["summary"]]
    if not runs:
        return None
    return summarize(
        [
            r["summary"]["agent_collisions"] / r["summary"]["collisions"]
            if r["summary"]["collisions"]
            else 0.0
            for r in runs
        ]
    )


def inproc_memory(seconds: float) -> float:
    """The peak RSS (MiB) of the approaches experiment's angle-distance run in process, in a
    process of its own started afresh (spawn): what `fleet run --transport inproc` needs."""
    import concurrent.futures  # lazy: only the memory phase needs it
    import multiprocessing  # lazy: only the memory phase needs it

    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_inproc_rss, seconds).result()


def _inproc_rss(seconds: float) -> float:
    import tempfile  # lazy: in the fresh process

    from fleet.lab.runs import run_job  # lazy: in the fresh process

    with tempfile.TemporaryDirectory() as d:
        r = run_job(
            {
                "condition": condition_of("approaches", "angle-distance"),
                "seed": 1,
                "duration": seconds,
                "transport": "inproc",
                "out": d,
            }
        )
    return r["summary"]["rss_mb"]["world"]
