"""`fleet sweep`: a grid over any `fleet run` option, times repeats, on either executor.

A grid is ``name=v1,v2 name=v1,...`` (the names of `fleet run`'s options, without the dashes)
or a TOML / JSON file of ``name = [v1, v2]``. Every point of the grid is a condition; each runs
``repeats`` times in lockstep with seeds S+1..S+R (S: ``--seed``, 0 by default), the same seeds
for every condition, so comparisons are paired. Results are written per run as they finish,
under a hash of the run's configuration (``results/``): a sweep started again runs only what
is missing. The report gives a table per condition with 95% intervals, a heatmap of the metric
across two parameters, and the best setting with how sure the sweep is of it.

The grid's parsing, the conditions and the figures are pure (tested without running anything);
``run_sweep`` runs them (lab/runs.py's ``run_work``) and writes the files.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import time
from pathlib import Path

from fleet.lab.conditions import Condition, slug
from fleet.lab.plots import pyplot
from fleet.lab.runs import RUN_COLUMNS, ResultStore, run_work
from fleet.monitor.stats import BOOTSTRAP, bootstrap, interval_text, paired, summarize
from fleet.run.options import SPEC, check_room, spec_of
from fleet.runtime import json_text
from fleet.wire.errors import ConfigError
from fleet.wire.toml import read_capped, tomllib

__all__ = [
    "DIGITS",
    "DURATION",
    "FIGURES",
    "label",
    "load_grid",
    "MAX_GRID_BYTES",
    "MAX_POINTS",
    "METRIC_TEXT",
    "METRICS",
    "NOT_SWEPT",
    "parse_grid",
    "parse_value",
    "point_name",
    "points",
    "QUICK_DURATION",
    "run_sweep",
    "sweep_figures",
    "sweep_work",
    "sweepable",
    "WHOLE_FROM",
    "write_sweep_plots",
    "write_sweep_report",
]

#: `fleet run` options a grid cannot vary: the run's name and files, its initial tables (a path
#: a remote worker cannot see), its clock (sweeps run in lockstep: deterministic) and its seed
#: (the repeats give the seeds).
NOT_SWEPT = ("run_id", "out", "qtables", "clock", "seed")

#: What the best setting minimises (lower is better for each).
METRICS = (
    "collisions_per_distance",
    "collisions",
    "collisions_per_agent_second",
    "negative_rewards",
    "leaves",
)

#: The figures the report gives per condition.
FIGURES = ("collisions_per_distance", "collisions", "distance", "leaves", "mean_reward")

DURATION, QUICK_DURATION = 300.0, 30.0
#: The most points a grid may have, and the most bytes a grid file may hold.
MAX_POINTS = 10_000
MAX_GRID_BYTES = 256 << 10


def sweepable() -> dict:
    """dest -> Option: the `fleet run` options a grid may vary."""

    return {o.dest: o for o in SPEC if o.dest not in NOT_SWEPT}


def _option(name: str):
    opts = sweepable()
    dest = name.strip().lstrip("-").replace("-", "_")
    if dest == "run":
        dest = "run_id"
    if dest in NOT_SWEPT:
        why = (
            "the repeats give the seeds: use --repeats"
            if dest == "seed"
            else "it is not a parameter of a run's outcome"
        )
        raise ConfigError(f"grid: {name!r} cannot be swept ({why})")
    if dest not in opts:
        raise ConfigError(
            f"grid: {name!r} is not a `fleet run` option; one of: "
            f"{', '.join(sorted(o.name.lstrip('-') for o in opts.values()))}"
        )
    return opts[dest]


def parse_value(o, text) -> object:
    """One grid value for option ``o`` from its text (or a TOML/JSON scalar)."""
    t = str(text).strip()
    try:
        if o.type is bool:
            low = t.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if o.type in (int, float) and not isinstance(text, (int, float)) and not t.isascii():
            raise ValueError  # (int() takes any script's digits: "٣" is 3; a grid is ASCII)
        if o.type is int:
            if isinstance(text, float) and not text.is_integer():
                raise ValueError
            return int(float(t)) if isinstance(text, float) else int(t)
        if o.type is float:
            v = float(t)
            if not math.isfinite(v):
                raise ValueError
            return v
    except ValueError:
        kind = {bool: "true or false", int: "a whole number", float: "a finite number"}[o.type]
        raise ConfigError(f"grid: {o.name.lstrip('-')}={t!r} is not {kind}") from None
    if o.choices and t not in o.choices:
        raise ConfigError(f"grid: {o.name.lstrip('-')} must be one of {', '.join(o.choices)}, got {t!r}")
    if not t:
        raise ConfigError(f"grid: {o.name.lstrip('-')} has an empty value")
    return t


def parse_grid(text: str) -> dict:
    """``'alpha=0.5,1.0 gamma=0.8'`` -> {dest: [values]}, in the order given; one line for any mistake."""
    grid: dict = {}
    words = text.split()
    if not words:
        raise ConfigError("grid: empty (give name=v1,v2 ...)")
    for word in words:
        name, sep, values = word.partition("=")
        if not sep or not name or not values:
            raise ConfigError(f"grid: {word!r} is not name=v1,v2,...")
        _add(grid, name, [v for v in values.split(",")])
    return grid


def load_grid(path: Path) -> dict:
    """A grid from a TOML (``alpha = [0.5, 1.0]``) or JSON (``{"alpha": [0.5, 1.0]}``) file; a
    single value is a list of one."""
    raw = read_capped(path, MAX_GRID_BYTES, "grid file")
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(raw.decode())
        else:
            data = json.loads(raw)
    except RecursionError:
        raise ConfigError(f"grid file {path}: nested too deep") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ConfigError(
            f"grid file {path}: not valid {'TOML' if path.suffix.lower() == '.toml' else 'JSON'} "
            f"({str(e).splitlines()[0][:120]})"
        ) from None
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"grid file {path}: expected a table of name = [values]")
    grid: dict = {}
    for name, values in data.items():
        vals = values if isinstance(values, list) else [values]
        if any(isinstance(v, (list, dict)) for v in vals):
            raise ConfigError(f"grid file {path}: {name} must be a value or a list of values")
        _add(grid, str(name), vals)
    return grid


def _add(grid: dict, name: str, values: list) -> None:
    o = _option(name)
    if o.dest in grid:
        raise ConfigError(f"grid: {o.name.lstrip('-')} is given twice")
    if not values:
        raise ConfigError(f"grid: {o.name.lstrip('-')} has no values")
    parsed = [parse_value(o, v) for v in values]
    if len(set(map(repr, parsed))) != len(parsed):
        raise ConfigError(f"grid: {o.name.lstrip('-')} lists a value twice")
    grid[o.dest] = parsed


def label(dest: str) -> str:
    """An option's name as a grid writes it (``tick-rate``)."""
    return sweepable()[dest].name.lstrip("-")


def points(grid: dict) -> list[dict]:
    """Every point of the grid ({dest: value}), the last parameter varying fastest; ConfigError
    past MAX_POINTS."""
    n = math.prod(len(v) for v in grid.values())  # portable: integers
    if n > MAX_POINTS:
        raise ConfigError(f"grid: {n:,} points, more than a sweep runs ({MAX_POINTS:,}): sweep fewer values")
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]


def point_name(point: dict) -> str:
    return " ".join(f"{label(k)}={_text(v)}" for k, v in point.items())


def _text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}" if abs(v) >= 1e-4 or v == 0 else repr(v)
    return str(v)


def sweep_work(
    grid: dict, base: dict, repeats: int, duration: float, out: Path, transport: str = "inproc"
) -> list[dict]:
    """The jobs of a sweep: each point's RunSpec (``spec_of``: the same checks as `fleet run`,
    so a bad value is refused before anything runs), ``repeats`` seeds each."""

    if repeats < 1:
        raise ConfigError(f"--repeats must be at least 1, got {repeats}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration must be a positive number of seconds, got {duration}")
    work = []
    checked: set = set()
    for p in points(grid):
        v = {**base, **p, "run_id": "sweep", "out": None, "qtables": None, "clock": "lockstep"}
        spec = spec_of(v, transport)
        world = spec.world.to_dict()
        key = json.dumps(world, sort_keys=True)
        if key not in checked:
            check_room(spec.world)
            checked.add(key)
        world.pop("seed")
        name = point_name(p)
        cond = Condition("sweep", name, world, spec.learner.to_dict())
        for k in range(1, repeats + 1):
            seed = int(base.get("seed") or 0) + k
            work.append(
                {
                    "condition": cond,
                    "seed": seed,
                    "duration": float(duration),
                    "transport": transport,
                    "out": str(out / "runs" / slug(name) / f"seed-{seed}"),
                    "params": p,
                }
            )
    return work


# ------------------------------------------------------------------------------------ figures
def _value(r: dict, key: str) -> float:
    v = r["summary"].get(key)
    return float(v) if v is not None else 0.0


def sweep_figures(
    grid: dict,
    results: list[dict],
    metric: str = "collisions_per_distance",
    heatmap: tuple[str, str] | None = None,
) -> dict:
    """Per condition, each figure's mean and 95% interval; the best setting (the lowest mean of
    ``metric``) and how sure the sweep is of it: its per-seed ratio to the runner-up with its
    interval, the seeds on which it beats the runner-up, and the share of bootstrap resamples of
    the seeds (paired: a resample takes every condition's run of a seed) in which it is still the
    best; the heatmap's cells (the metric's mean over seeds and over the other parameters)."""
    if metric not in METRICS:
        raise ConfigError(f"--metric must be one of {', '.join(METRICS)}, got {metric!r}")
    by_cond: dict[str, list[dict]] = {}
    for r in results:
        by_cond.setdefault(r["condition"], []).append(r)
    conds = []
    for p in points(grid):
        name = point_name(p)
        runs = sorted(by_cond.get(name, []), key=lambda r: r["seed"])
        if not runs:
            continue
        row = {
            "name": name,
            "params": {label(k): v for k, v in p.items()},
            "runs": len(runs),
            "seeds": [r["seed"] for r in runs],
            "digests": [r["summary"].get("digest") for r in runs],
        }
        for key in dict.fromkeys((*FIGURES, metric)):
            row[key] = summarize([_value(r, key) for r in runs])
        conds.append(row)
    fig: dict = {"grid": {label(k): v for k, v in grid.items()}, "metric": metric, "conditions": conds}
    if not conds:
        return fig
    ranked = sorted(conds, key=lambda c: c[metric]["mean"])
    best = ranked[0]
    b = {"name": best["name"], "params": best["params"], metric: best[metric]}
    if len(ranked) > 1:
        second = ranked[1]
        runs_b = {r["seed"]: _value(r, metric) for r in by_cond[best["name"]]}
        runs_s = {r["seed"]: _value(r, metric) for r in by_cond[second["name"]]}
        seeds = sorted(set(runs_b) & set(runs_s))
        b["runner_up"] = second["name"]
        b["ratio_to_runner_up"] = paired(runs_b, runs_s, lambda x, y: x / y if y else 1.0)
        b["beats_runner_up"] = {"seeds": sum(runs_b[s] < runs_s[s] for s in seeds), "of": len(seeds)}
        b["p_best"] = _bootstrap_best(by_cond, [c["name"] for c in conds], best["name"], metric)
        hi = b["ratio_to_runner_up"]["hi"]
        b["clear"] = bool(len(seeds) > 1 and hi is not None and hi < 1.0)
    fig["best"] = b
    fig["heatmap"] = _heatmap(grid, conds, metric, heatmap)
    return fig


def _bootstrap_best(by_cond: dict, names: list[str], best: str, metric: str) -> float | None:
    """The share of paired bootstrap resamples of the seeds (``BOOTSTRAP`` of them) in which
    ``best`` keeps the lowest mean."""
    seeds = sorted(set.intersection(*(set(r["seed"] for r in by_cond[n]) for n in names)))
    if len(seeds) < 2:
        return None
    table = {n: {r["seed"]: _value(r, metric) for r in by_cond[n]} for n in names}

    def keeps(pick: list[int]) -> bool:
        sample = [seeds[i] for i in pick]
        means = {n: sum(table[n][s] for s in sample) for n in names}
        return min(means, key=lambda n: (means[n], n != best)) == best

    wins = bootstrap(len(seeds), keeps)
    return sum(wins) / len(wins) if wins else None


def _heatmap(grid: dict, conds: list[dict], metric: str, chosen: tuple[str, str] | None) -> dict | None:
    varying = [label(k) for k, v in grid.items() if len(v) > 1]
    if chosen is not None:
        for c in chosen:
            if c not in [label(k) for k in grid]:
                raise ConfigError(
                    f"--heatmap: {c!r} is not a parameter of the grid ({', '.join(label(k) for k in grid)})"
                )
        if chosen[0] == chosen[1]:
            raise ConfigError("--heatmap needs two different parameters")
        x, y = chosen
    elif len(varying) >= 2:
        x, y = varying[0], varying[1]
    elif len(varying) == 1:
        x, y = varying[0], None
    else:
        return None
    xs = grid[_option(x).dest]
    ys = grid[_option(y).dest] if y else [None]
    cells = []
    for yv in ys:
        row = []
        for xv in xs:
            vals = [
                c[metric]["mean"]
                for c in conds
                if c["params"][x] == xv and (y is None or c["params"][y] == yv)
            ]
            row.append(sum(vals) / len(vals) if vals else None)
        cells.append(row)
    others = [label(k) for k in grid if label(k) not in (x, y) and len(grid[k]) > 1]
    return {"x": x, "y": y, "xs": xs, "ys": ys if y else [], "cells": cells, "averaged_over": others}


# ------------------------------------------------------------------------------------ running
def run_sweep(
    grid: dict,
    base: dict,
    out: Path,
    repeats: int = 3,
    duration: float = DURATION,
    executor=None,
    jobs: int = 2,
    metric: str = "collisions_per_distance",
    heatmap: tuple[str, str] | None = None,
    fresh: bool = False,
    transport: str = "inproc",
    command: str = "",
    work: list[dict] | None = None,
) -> dict:
    """Run (or resume) a sweep into ``out``; write runs.csv, sweep.json, the plots and report.md.
    ``work``: ``sweep_work``'s jobs for these arguments, when the caller has checked them already."""
    if metric not in METRICS:
        raise ConfigError(f"--metric must be one of {', '.join(METRICS)}, got {metric!r}")
    if work is None:
        work = sweep_work(grid, base, repeats, duration, out, transport)
    if heatmap is not None:
        _heatmap(grid, [], metric, heatmap)  # a bad --heatmap: one line, before anything runs
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    results, counts = run_work(
        work, jobs, label="sweep", executor=executor, store=ResultStore(out / "results"), resume=not fresh
    )
    wall = time.monotonic() - t0
    fig = sweep_figures(grid, results, metric, heatmap)
    fig["meta"] = {
        "repeats": repeats,
        "duration": duration,
        "transport": transport,
        "wall_seconds": round(wall, 1),
        "command": command,
        "where": _where(results),
        **counts,
        "executor_detail": executor.describe() if executor is not None else f"local, {jobs} processes",
    }
    _write_sweep_runs(out, grid, work, results)
    (out / "sweep.json").write_text(json_text(fig, indent=2) + "\n")
    plots = write_sweep_plots(out, fig)
    write_sweep_report(out, fig, plots)
    return fig


def _where(results: list[dict]) -> dict:
    """How many runs each worker ran (this sweep's and the resumed ones')."""
    counts: dict = {}
    for r in results:
        w = r.get("ran_on", "?")
        counts[w] = counts.get(w, 0) + 1
    return counts


def _write_sweep_runs(out: Path, grid: dict, work: list[dict], results: list[dict]) -> None:
    by = {(r["condition"], r["seed"]): r for r in results}
    names = [label(k) for k in grid]
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("condition", *names, "seed", *RUN_COLUMNS, "rss_world_mb", "rss_agent_max_mb", "digest"))
        for job in work:
            r = by.get((job["condition"].name, job["seed"]))
            if r is None:
                continue
            s = r["summary"]
            w.writerow(
                (
                    job["condition"].name,
                    *(_text(job["params"][k]) for k in grid),
                    job["seed"],
                    *(s.get(c) for c in RUN_COLUMNS),
                    s["rss_mb"]["world"],
                    s["rss_mb"]["agent_max"],
                    s.get("digest"),
                )
            )


# ------------------------------------------------------------------------------------ report
METRIC_TEXT = {
    "collisions_per_distance": "collisions per px",
    "collisions": "collisions",
    "collisions_per_agent_second": "collisions per agent-second",
    "negative_rewards": "negative rewards",
    "leaves": "leaves",
}


def write_sweep_plots(out: Path, fig: dict) -> list[str]:
    """heatmap.png (two parameters) or metric.png (one), if matplotlib is there."""
    hm = fig.get("heatmap")
    if not hm:
        return []
    plt = pyplot("fleet sweep")
    if plt is None:
        return []
    what = METRIC_TEXT[fig["metric"]]
    note = (
        f" (mean over seeds and {', '.join(hm['averaged_over'])})"
        if hm["averaged_over"]
        else " (mean over seeds)"
    )
    if hm["y"] is None:
        conds = fig["conditions"]
        f, ax = plt.subplots(figsize=(6, 4))
        xs = [str(_text(x)) for x in hm["xs"]]
        stats = [next((c[fig["metric"]] for c in conds if c["params"][hm["x"]] == x), None) for x in hm["xs"]]
        means = [s["mean"] if s else math.nan for s in stats]
        err = [
            [m - s["lo"] if s else 0 for m, s in zip(means, stats)],
            [s["hi"] - m if s else 0 for m, s in zip(means, stats)],
        ]
        ax.errorbar(xs, means, yerr=err, fmt="o-", capsize=4)
        ax.set_xlabel(hm["x"])
        ax.set_ylabel(what)
        ax.set_title(f"{what} by {hm['x']}, 95% intervals", fontsize=10)
        f.tight_layout()
        f.savefig(out / "metric.png", dpi=110)
        plt.close(f)
        return ["metric.png"]
    import numpy as np  # lazy: imported at the CLI's start, kept light

    cells = np.array([[math.nan if v is None else v for v in row] for row in hm["cells"]], dtype=float)
    f, ax = plt.subplots(figsize=(1.6 + 1.1 * len(hm["xs"]), 1.4 + 0.8 * len(hm["ys"])))
    im = ax.imshow(cells, cmap="viridis_r", origin="lower", aspect="auto")
    ax.set_xticks(range(len(hm["xs"])), [_text(x) for x in hm["xs"]])
    ax.set_yticks(range(len(hm["ys"])), [_text(y) for y in hm["ys"]])
    ax.set_xlabel(hm["x"])
    ax.set_ylabel(hm["y"])
    finite = cells[np.isfinite(cells)]
    mid = float(finite.mean()) if finite.size else 0.0
    for i in range(cells.shape[0]):
        for j in range(cells.shape[1]):
            if np.isfinite(cells[i, j]):
                ax.text(
                    j,
                    i,
                    f"{cells[i, j]:.3g}",
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if cells[i, j] > mid else "black",
                )
    f.colorbar(im, ax=ax, label=what)
    ax.set_title(f"{what}{note}", fontsize=9)
    f.tight_layout()
    f.savefig(out / "heatmap.png", dpi=110)
    plt.close(f)
    return ["heatmap.png"]


#: The sweep report's figures: 4 significant digits, whole from 1,000 on (``interval_text``).
DIGITS, WHOLE_FROM = 4, 1000.0


def write_sweep_report(out: Path, fig: dict, plots: list[str]) -> None:
    metric, meta = fig["metric"], fig.get("meta", {})
    what = METRIC_TEXT[metric]
    lines = ["# Sweep", ""]
    if meta.get("command"):
        lines += [f"`{meta['command']}`", ""]
    grid_text = "; ".join(f"{k} = " + ", ".join(_text(x) for x in v) for k, v in fig["grid"].items())
    lines += [
        f"Grid: {grid_text}; "
        f"{meta.get('repeats')} repeats per condition (paired seeds), {meta.get('duration'):g} "
        "simulated s per "
        f"run, lockstep, {meta.get('transport')}.",
        f"Executor: {meta.get('executor_detail')}. Runs: {meta.get('runs')} ({meta.get('ran')} run now, "
        f"{meta.get('resumed')} resumed from an earlier start, {meta.get('retried')} retried after a lost "
        f"worker); {meta.get('wall_seconds')} s wall.",
        "",
    ]
    b = fig.get("best")
    if b:
        lines += [
            "## Best setting",
            "",
            f"Lowest mean {what}: **{b['name']}**, {interval_text(b[metric], DIGITS, WHOLE_FROM)}.",
        ]
        if "runner_up" in b:
            r = b["ratio_to_runner_up"]
            beats = b["beats_runner_up"]
            lines.append(
                f"Against the runner-up ({b['runner_up']}), per seed: {what} ratio "
                f"{interval_text(r, 3, WHOLE_FROM)}, lower on "
                f"{beats['seeds']} of {beats['of']} seeds."
            )
            if b.get("p_best") is not None:
                rough = f" (with {beats['of']} seeds, a rough figure)" if beats["of"] < 5 else ""
                lines.append(
                    f"It stays the best in {100 * b['p_best']:.0f}% of {BOOTSTRAP} paired bootstrap "
                    f"resamples of the seeds{rough}."
                )
            lines.append(
                "The ratio's 95% interval is below 1: the best is better than the runner-up."
                if b["clear"]
                else "The ratio's 95% interval reaches 1: this sweep cannot tell the best from the runner-up "
                "(more repeats, or a longer duration, would)."
            )
        lines.append("")
    for p in plots:
        lines += [f"![{p}]({p})", ""]
    names = list(fig["grid"])
    lines += [
        "## Conditions",
        "",
        f"Sorted by mean {what}; mean [95% interval] over the seeds.",
        "",
        "| "
        + " | ".join(
            (*names, "runs", "collisions per px", "collisions", "distance px", "leaves", "mean reward")
        )
        + " |",
        "|" + "---|" * (len(names) + 6),
    ]
    for c in sorted(fig["conditions"], key=lambda c: c[metric]["mean"]):
        lines.append(
            "| "
            + " | ".join(
                (
                    *(_text(c["params"][n]) for n in names),
                    str(c["runs"]),
                    interval_text(c["collisions_per_distance"], DIGITS, WHOLE_FROM),
                    interval_text(c["collisions"], DIGITS, WHOLE_FROM),
                    interval_text(c["distance"], 5, WHOLE_FROM),
                    interval_text(c["leaves"], DIGITS, WHOLE_FROM),
                    interval_text(c["mean_reward"], DIGITS, WHOLE_FROM),
                )
            )
            + " |"
        )
    lines += [
        "",
        "Files: runs.csv (one row per run, with its digest), sweep.json (these figures), results/ (one "
        "file per run, by configuration hash: what a restart does not run again), runs/<condition>/seed-N/.",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))
