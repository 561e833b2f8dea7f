"""`fleet experiment throughput`: how many carts a layout takes, what congestion costs, and
whether learning beats a reactive controller (beyond the paper: issues 31 and 32).

For each scenario (the three shipped ones by default, or ``--scenario FILE``), each carrier
design (lab/conditions.py ``CARRIERS``: the reactive controller and the goal-directed learners)
and each fleet size, ``repeats`` lockstep runs in process (seeds 1..R, paired: the same seed
gives every design the same bag arrivals), and for the same sizes and seeds the **ghost carts**
(``fleet.baggage.ghosts``: the routes at the carts' speed, through one another), the free-flow
limit. Figures per design and size: bags per hour, delivery time p50/p95, bags waiting at the
end, utilisation, collisions per delivery and per px, leaves, and the **congestion loss**
1 - throughput / the ghosts' throughput (per seed, then summarised); per design the **knee**,
the smallest size past which the next size adds less than 5% throughput, with a bootstrap
interval over the seeds. Outputs: runs.csv, figures.json, plots and report.md in ``out``.
"""

from __future__ import annotations

import time
from pathlib import Path

from fleet.baggage.ghosts import GhostFleet, free_flow_per_hour
from fleet.baggage.lanes import Lanes
from fleet.lab.conditions import (
    CARRIERS,
    CART_COUNTS,
    DURATION,
    QUICK,
    QUICK_COUNTS,
    SCENARIOS,
    learns,
    scenario_tag,
    slug,
    throughput_conditions,
)
from fleet.lab.plots import pyplot
from fleet.lab.runs import ResultStore, run_work, warm_up, write_runs
from fleet.monitor.stats import BOOTSTRAP, bootstrap, ci_text, percentile_bounds, summarize
from fleet.runtime import json_text
from fleet.wire.errors import ConfigError
from fleet.wire.scenario import load_scenario
from fleet.wire.world_config import WorldConfig

__all__ = [
    "DESIGN_TEXT",
    "findings",
    "ghost_runs",
    "heatmap_runs",
    "HEATMAP_SCENARIO",
    "JAMS_PER_HOUR",
    "knee",
    "KNEE_GAIN",
    "knee_interval",
    "per_hour",
    "QUICK_REPEATS",
    "run_throughput",
    "throughput_figures",
    "WARMUP_SEED",
    "write_plots",
    "write_report",
]

#: Each carrier design as the report names it.
DESIGN_TEXT = {
    "reactive": "`reactive`, the controller with no learning (docs/baggage.md)",
    "angle-distance": "`angle-distance`, a goal-directed learner (`--goal`: states x 8 goal sectors, "
    "potential-based shaping)",
    "cardinal": "`cardinal`, the same on the cardinal approach",
    "cardinal negotiation": "`cardinal negotiation`, with agent-to-agent negotiation",
    "angle-distance negotiation": "`angle-distance negotiation`, the same (the congestion study's best "
    "coordination design: docs/results/congestion)",
}

#: A size is past the knee when the next one adds less than this share of throughput.
KNEE_GAIN = 0.05
#: The --quick experiment's seeds (unless --repeats says fewer).
QUICK_REPEATS = 3
#: The seed of the learners' warm-up runs (none of the measured runs' seeds 1..R).
WARMUP_SEED = 1001


def run_throughput(
    out: Path,
    scenarios=SCENARIOS,
    counts=None,
    repeats: int = 10,
    duration: float | None = None,
    jobs: int = 1,
    quick: bool = False,
    executor=None,
    resume: bool = False,
    warmup: float | None = None,
    designs=None,
) -> dict:
    """Run the experiment; write every file to ``out``; return the figures. ``warmup``: the
    simulated seconds of the learners' training run before the measured ones (default: the
    measured runs' duration; 0: from empty tables); ``designs``: the carrier designs (names of
    CARRIERS; default every one)."""
    designs = tuple(designs or CARRIERS)
    unknown = [x for x in designs if x not in CARRIERS]
    if unknown or not designs or len(set(designs)) != len(designs):
        raise ConfigError(
            f"designs must be distinct names among {', '.join(CARRIERS)}, got {','.join(designs)}"
        )
    if repeats < 1:
        raise ConfigError(f"repeats must be at least 1, got {repeats}")
    if duration is not None and not duration > 0:
        raise ConfigError(f"duration must be positive, got {duration}")
    counts = tuple(counts or (QUICK_COUNTS if quick else CART_COUNTS))
    if not counts or any(n < 1 for n in counts) or list(counts) != sorted(set(counts)):
        raise ConfigError(f"cart counts must be positive and ascending, got {','.join(map(str, counts))}")
    if quick:
        repeats = min(repeats, QUICK_REPEATS)
    d = duration if duration is not None else (QUICK if quick else DURATION)["throughput"]
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    warm = d if warmup is None else warmup
    conds = [c for sc in scenarios for c in throughput_conditions(sc, counts, designs)]
    store = ResultStore(out / "results")
    tables: dict[str, dict] = {}
    learners = [c for c in conds if learns(c)]
    if warm > 0 and learners:  # the warm-up: one training run per learner condition, its tables kept
        tables = warm_up(
            learners, warm, WARMUP_SEED, out / "warmup", jobs, executor=executor, store=store, resume=resume
        )
    work = []
    for cond in conds:
        for seed in range(1, repeats + 1):
            work.append(
                {
                    "condition": cond,
                    "seed": seed,
                    "duration": d,
                    "transport": "inproc",
                    "out": str(out / "runs" / slug(cond.name) / f"seed-{seed}"),
                    "record": False,
                    **({"tables": tables[cond.name]} if cond.name in tables else {}),
                }
            )
    results, n = run_work(work, jobs, label="throughput", executor=executor, store=store, resume=resume)
    ghosts = {sc: ghost_runs(sc, counts, repeats, d) for sc in scenarios}
    results.sort(key=lambda r: (r["condition"], r["seed"]))
    write_runs(out, results)
    fig = throughput_figures(results, ghosts, counts)
    heat = heatmap_runs(out, fig, d, tables, jobs, executor, store, resume, designs)
    fig["meta"] = {
        "repeats": repeats,
        "duration": d,
        "warmup": warm,
        "warmup_seed": WARMUP_SEED,
        "counts": list(counts),
        "quick": quick,
        "jobs": jobs,
        "scenarios": [str(s) for s in scenarios],
        "designs": list(designs),
        "contact": ",".join(sorted({str(c.world.get("contact", "pass")) for c in conds})),
        "wall_seconds": round(time.monotonic() - t0, 1),
        **n,
        "durations": {"throughput": d},
    }
    (out / "figures.json").write_text(json_text(fig, indent=2) + "\n")
    write_report(out, fig, write_plots(out, fig, heat))
    return fig


#: The scenario whose congestion heatmap the report draws, at its ghosts' knee.
HEATMAP_SCENARIO = "hall"


def heatmap_runs(
    out: Path,
    fig: dict,
    seconds: float,
    tables: dict,
    jobs: int,
    executor=None,
    store=None,
    resume: bool = False,
    designs=tuple(CARRIERS),
) -> dict[str, Path]:
    """One recorded run (seed 1) of each design in the baggage hall at its ghosts' knee, for
    the report's heatmap of where carts collide and wait: {design: its run directory} (empty
    when the hall is not among the scenarios). A recorded run is the same run as the
    unrecorded one (the recorder only listens)."""
    by = fig["scenarios"].get(HEATMAP_SCENARIO)
    knee = by and by["ghost_knee"]["knee"]
    if not knee:
        return {}
    conds = throughput_conditions(HEATMAP_SCENARIO, (knee,), designs)
    work = [
        {
            "condition": c,
            "seed": 1,
            "duration": seconds,
            "transport": "inproc",
            "record": True,
            "out": str(out / "heatmap" / slug(c.name)),
            **({"tables": tables[c.name]} if c.name in tables else {}),
        }
        for c in conds
    ]
    run_work(work, jobs, label="heatmap", executor=executor, store=store, resume=resume)
    return {c.name.split(" ", 1)[1].rsplit(" ", 1)[0]: Path(w["out"]) for c, w in zip(conds, work)}


def ghost_runs(scenario: str, counts, repeats: int, seconds: float) -> dict:
    """The ghosts at each count, seeds 1..repeats: {carts: {"per_hour", "arrived" (bags that came,
    per hour): one per seed; "limit": the free-flow rate on paper, "fleet_limit": the fleet's
    rate alone (bags always waiting)}}."""
    sc = load_scenario(scenario)
    lanes = Lanes(sc)
    w = WorldConfig()
    out = {}
    for n in counts:
        runs = [
            GhostFleet(sc, n, w.speed, w.tick_rate, seed, lanes).run(seconds)
            for seed in range(1, repeats + 1)
        ]
        out[n] = {
            "per_hour": [f["per_hour"] for f in runs],
            "arrived": [round(f["bags"] * 3600.0 / seconds, 3) for f in runs],  # the bags that came, per hour
            "limit": round(free_flow_per_hour(sc, n, w.speed, w.tick_rate, lanes), 3),
            "fleet_limit": round(free_flow_per_hour(sc, n, w.speed, w.tick_rate, lanes, saturated=True), 3),
        }
    return out


#: The summary's contact and jam figures the report gives per simulated hour (docs/formats.md,
#: "Contacts, stuck carts and deadlocks"): contacts, stuck cart-seconds, deadlocks.
JAMS_PER_HOUR = ("contacts", "stuck_seconds", "deadlocks")


def per_hour(per: dict[int, dict], seeds: list[int], key: str) -> list[float]:
    """Each seed's summary figure ``key`` per simulated hour (x 3600 / sim_seconds), for the
    summaries that have it."""
    return [per[s][key] * 3600.0 / per[s]["sim_seconds"] for s in seeds if per[s].get(key) is not None]


def _per_seed(results: list[dict], name: str) -> dict[int, dict]:
    return {r["seed"]: r["summary"] for r in results if r["condition"] == name}


def knee(curve: list[float], counts) -> int | None:
    """The smallest count past which the next count adds less than KNEE_GAIN of throughput
    (None: every step still adds that much, or there is no throughput)."""
    for i in range(len(counts) - 1):
        if curve[i] > 0 and curve[i + 1] < (1.0 + KNEE_GAIN) * curve[i]:
            return counts[i]
    return None


def knee_interval(rates: list[list[float]], counts, resamples: int = BOOTSTRAP) -> dict:
    """The knee of the mean curve, and its 95% bootstrap interval: the seeds resampled with
    replacement ``resamples`` times (the same resample at every count: the runs are paired by
    seed)."""
    m = len(rates[0]) if rates else 0
    mean = [sum(r) / len(r) for r in rates]
    k = knee(mean, counts)

    def knee_at(pick: list[int]) -> int:
        kb = knee([sum(r[j] for j in pick) / m for r in rates], counts)
        return counts.index(kb) if kb is not None else len(counts)

    ks = bootstrap(m, knee_at, resamples) if m > 1 else []
    if not ks:
        return {"knee": k, "lo": k, "hi": k, "none_share": 0.0 if k is not None else 1.0}
    lo, hi = percentile_bounds(ks)
    name = lambda i: counts[i] if i < len(counts) else None  # noqa: E731 (past the largest count: None)
    return {
        "knee": k,
        "lo": name(lo),
        "hi": name(hi),
        "none_share": round(ks.count(len(counts)) / len(ks), 3),
    }


def throughput_figures(results: list[dict], ghosts: dict, counts) -> dict:
    """The figures of ``results`` beside the ghosts' (``ghost_runs`` of each scenario)."""
    fig: dict = {"scenarios": {}}
    tags = {r["condition"].split(" ", 1)[0] for r in results}
    for sc, g in ghosts.items():
        tag = scenario_tag(sc)
        if tag not in tags:
            continue
        by: dict = {"ghosts": {}, "designs": {}}
        for n in counts:
            gh = g[n]["per_hour"]
            arrived = g[n].get("arrived") or []
            # what the ghosts could deliver: the bags that came, or the fleet's rate on paper if fewer
            bound = [min(a, g[n].get("fleet_limit", g[n]["limit"])) for a in arrived]
            by["ghosts"][str(n)] = {
                "per_hour": summarize(gh),
                "limit": g[n]["limit"],
                "arrived": summarize(arrived),
                "fleet_limit": g[n].get("fleet_limit"),
                "share_of_bound": summarize([x / b for x, b in zip(gh, bound) if b > 0]),
            }
        for design in CARRIERS:
            rows, rates = {}, []
            for n in counts:
                per = _per_seed(results, f"{tag} {design} {n}")
                if not per:
                    continue
                seeds = sorted(per)
                bags = [per[s]["bags"] for s in seeds]
                ph = [b["per_hour"] for b in bags]
                gh = g[n]["per_hour"]
                loss = [1.0 - p / gh[s - 1] for p, s in zip(ph, seeds) if gh[s - 1] > 0]
                per_delivery = [
                    per[s]["collisions"] / b["delivered"] for s, b in zip(seeds, bags) if b["delivered"]
                ]
                rows[str(n)] = {
                    "per_hour": summarize(ph),
                    "loss": summarize(loss),
                    "delivery_p50": summarize(
                        [b["delivery_s"]["p50"] for b in bags if b["delivery_s"]["p50"] is not None]
                    ),
                    "delivery_p95": summarize(
                        [b["delivery_s"]["p95"] for b in bags if b["delivery_s"]["p95"] is not None]
                    ),
                    # (each seed's, for the plot of their spread at the knee)
                    "delivery_seeds": [
                        [b["delivery_s"]["p50"], b["delivery_s"]["p95"]]
                        for b in bags
                        if b["delivery_s"]["p50"] is not None
                    ],
                    "waiting": summarize([b["waiting"] for b in bags]),
                    "utilisation": summarize([b["utilisation"] for b in bags]),
                    "collisions_per_delivery": summarize(per_delivery),
                    "runs_with_a_delivery": len(per_delivery),
                    "collisions_per_distance": summarize([per[s]["collisions_per_distance"] for s in seeds]),
                    "leaves": summarize([per[s]["leaves"] for s in seeds]),
                    "reroutes": summarize([b.get("reroutes", 0) for b in bags]),
                    # contact and jams per simulated hour (none for a result stored before them)
                    **{f"{k}_per_hour": summarize(per_hour(per, seeds, k)) for k in JAMS_PER_HOUR},
                }
                rates.append(ph)
            if rows:
                done = [n for n in counts if str(n) in rows]
                rows_k = knee_interval(rates, done)
                at = rows_k["knee"]
                by["designs"][design] = {
                    "by_carts": rows,
                    "knee": rows_k,
                    "at_knee": rows.get(str(at)) if at is not None else None,
                }
        gk = knee_interval([g[n]["per_hour"] for n in counts], list(counts))
        by["ghost_knee"] = gk
        fig["scenarios"][tag] = by
    fig["findings"] = findings(fig)
    return fig


def _knee(k: dict) -> str:
    """A knee and its interval ('none': past the largest count, or no throughput)."""
    name = lambda v: "none" if v is None else str(v)  # noqa: E731
    return f"{name(k['knee'])} [{name(k['lo'])}, {name(k['hi'])}]"


def findings(fig: dict) -> list[str]:
    """What the figures say, computed (no sentence is written by hand for a result)."""
    out = []
    for tag, by in fig["scenarios"].items():
        gk = by["ghost_knee"]["knee"]
        out.append(
            f"{tag}: the ghosts' knee (free flow) is "
            + (f"at {gk} carts" if gk is not None else "past the largest count (or they delivered nothing)")
        )
        for design, d in by["designs"].items():
            k = d["knee"]
            rows = d["by_carts"]
            top = max(rows, key=lambda n: rows[n]["per_hour"]["mean"] or 0.0)
            r = rows[top]
            at_knee = rows.get(str(k["knee"])) if k["knee"] is not None else None
            out.append(
                f"{tag}, {design}: at most {ci_text(r['per_hour'], 1)} bags an hour (at {top} carts), "
                "congestion "
                f"loss there {ci_text(r['loss'], 2)}; knee {_knee(k)}"
                + (f", congestion loss at the knee {ci_text(at_knee['loss'], 2)}" if at_knee else "")
            )
        if by["designs"]:
            learners = [x for x in by["designs"] if x != "reactive"]
            rx = by["designs"].get("reactive")
            for design in learners:
                d = by["designs"][design]
                n = rx["knee"]["knee"] if rx and rx["knee"]["knee"] is not None else None
                if n is None or str(n) not in d["by_carts"] or str(n) not in rx["by_carts"]:
                    continue
                a, b = d["by_carts"][str(n)]["per_hour"], rx["by_carts"][str(n)]["per_hour"]
                apart = a["lo"] > b["hi"] or a["hi"] < b["lo"]
                verdict = (
                    "more than"
                    if a["mean"] > b["mean"] and apart
                    else "fewer than"
                    if a["mean"] < b["mean"] and apart
                    else "not apart from"
                )
                out.append(
                    f"{tag}: at the reactive controller's knee ({n} carts) the {design} learners deliver "
                    f"{ci_text(a, 1)} bags an hour, {verdict} the reactive controller's {ci_text(b, 1)}"
                )
            out += _goal(tag, by, learners)
    return out


def _goal(tag: str, by: dict, learners: list[str]) -> list[str]:
    """Issue 32's goal, judged at the ghosts' knee: a learner design whose throughput is at
    least 80% of the ghosts' (congestion loss at most 0.2) and above the reactive
    controller's with the intervals apart; else how far the best learners are."""
    n = by["ghost_knee"]["knee"]
    rx = by["designs"].get("reactive")
    if n is None or not learners or rx is None or str(n) not in rx["by_carts"]:
        return []
    best = max(
        learners,
        key=lambda x: by["designs"][x]["by_carts"].get(str(n), {}).get("per_hour", {}).get("mean") or 0.0,
    )
    row = by["designs"][best]["by_carts"].get(str(n))
    if row is None or row["loss"]["mean"] is None:
        return []
    a, b, loss = row["per_hour"], rx["by_carts"][str(n)]["per_hour"], row["loss"]
    share = {"mean": 1.0 - loss["mean"], "lo": 1.0 - loss["hi"], "hi": 1.0 - loss["lo"]}
    met = loss["mean"] <= 0.2 and a["lo"] > b["hi"]
    return [
        f"{tag}: the goal (at the ghosts' knee, {n} carts: learners at 80% of the ghosts' throughput or "
        "more, and above the reactive controller's with the intervals apart) is "
        f"{'met' if met else 'not met'}: the "
        f"best learners ({best}) deliver {ci_text(a, 1)} bags an hour, {ci_text(share, 3)} of the ghosts' "
        f"(congestion loss {ci_text(loss, 2)}), the reactive controller {ci_text(b, 1)}"
    ]


def write_plots(out: Path, fig: dict, heat: dict | None = None) -> list[str]:
    plt = pyplot()
    if plt is None:
        return []
    made = _delivery_plots(plt, out, fig) + _heatmap_plot(plt, out, heat or {}, fig)
    for tag, by in fig["scenarios"].items():
        f, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        gx = [int(n) for n in by["ghosts"]]
        gm = [by["ghosts"][n]["per_hour"]["mean"] for n in by["ghosts"]]
        a1.plot(gx, gm, color="#888", ls="--", marker="o", label="ghosts (free flow)")
        a1.plot(
            gx,
            [by["ghosts"][n]["limit"] for n in by["ghosts"]],
            color="#bbb",
            ls=":",
            label="free flow on paper",
        )
        for design, d in by["designs"].items():
            xs = [int(n) for n in d["by_carts"]]
            for ax, key in ((a1, "per_hour"), (a2, "loss")):
                ss = [d["by_carts"][n][key] for n in d["by_carts"]]
                keep = [(x, s) for x, s in zip(xs, ss) if s["mean"] is not None]
                if not keep:
                    continue
                (line,) = ax.plot(
                    [x for x, _ in keep], [s["mean"] for _, s in keep], marker="o", label=design
                )
                ax.fill_between(
                    [x for x, _ in keep],
                    [s["lo"] for _, s in keep],
                    [s["hi"] for _, s in keep],
                    color=line.get_color(),
                    alpha=0.15,
                )
        a1.set_xlabel("carts")
        a1.set_ylabel("bags delivered per hour")
        a1.set_title(f"{tag}: throughput (bands: 95% intervals)", fontsize=10)
        a2.set_xlabel("carts")
        a2.set_ylabel("congestion loss: 1 - throughput / ghosts'")
        a2.set_title(f"{tag}: what congestion costs", fontsize=10)
        made.append(_save(plt, f, (a1, a2), out / f"throughput_{slug(tag)}.png", 7))
    return made


def _save(plt, f, axes, path: Path, legend: int) -> str:
    """Grid and legend on ``axes``, then ``f`` written to ``path`` and closed: its file name."""
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=legend)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)
    return path.name


def _delivery_plots(plt, out: Path, fig: dict) -> list[str]:
    """Per scenario: each design's delivery times (every seed's p50 and p95) at the ghosts' knee."""
    made = []
    for tag, by in fig["scenarios"].items():
        k = by["ghost_knee"]["knee"]
        cols = [
            (d, v["by_carts"].get(str(k), {}).get("delivery_seeds") or []) for d, v in by["designs"].items()
        ]
        cols = [(d, v) for d, v in cols if v]
        if k is None or not cols:
            continue
        f, ax = plt.subplots(figsize=(7.5, 4))
        for i, (design, seeds) in enumerate(cols):
            for j, (what, colour) in enumerate((("p50", "#1f77b4"), ("p95", "#d62728"))):
                ys = [s[j] for s in seeds]
                ax.scatter(
                    [i + (j - 0.5) * 0.25] * len(ys),
                    ys,
                    s=18,
                    color=colour,
                    alpha=0.7,
                    label=what if i == 0 else None,
                )
        ax.set_xticks(range(len(cols)), [d for d, _ in cols], fontsize=8)
        ax.set_ylabel("delivery time, arrival to drop (s)")
        ax.set_title(f"{tag}: delivery times at {k} carts (the ghosts' knee), one dot per seed", fontsize=10)
        made.append(_save(plt, f, (ax,), out / f"delivery_{slug(tag)}.png", 8))
    return made


def _heatmap_plot(plt, out: Path, heat: dict, fig: dict) -> list[str]:
    """The hall's heatmap (collisions red, waits blue) of each design's recorded run at its knee."""
    from fleet.run.replay import heat_image  # lazy: the recording reader, only for this plot

    runs = [(d, p) for d, p in heat.items() if (p / "run.mcap").exists() or list(p.glob("*.mcap"))]
    if not runs:
        return []
    knee = fig["scenarios"][HEATMAP_SCENARIO]["ghost_knee"]["knee"]
    f, axes = plt.subplots((len(runs) + 1) // 2, 2, figsize=(12, 3.6 * ((len(runs) + 1) // 2)), squeeze=False)
    for ax, (design, path) in zip(axes.ravel(), runs):
        ax.imshow(heat_image(path, 0.6))
        ax.set_title(f"{design}, {knee} carts, seed 1", fontsize=9)
        ax.axis("off")
    for ax in axes.ravel()[len(runs) :]:
        ax.axis("off")
    f.suptitle(
        f"{HEATMAP_SCENARIO}: where carts collided (red) and waited (blue), one run at the ghosts' knee",
        fontsize=10,
    )
    f.tight_layout()
    name = f"heatmap_{HEATMAP_SCENARIO}.png"
    f.savefig(out / name, dpi=100)
    plt.close(f)
    return [name]


def write_report(out: Path, fig: dict, plots: list[str]) -> None:
    meta = fig.get("meta", {})
    learners_run = any(d != "reactive" for d in meta.get("designs", CARRIERS))
    lines = [
        "# Throughput: how many carts a layout takes, and what congestion costs",
        "",
        f"Every figure below is computed from runs.csv and figures.json (`fleet experiment throughput`): "
        f"{meta.get('repeats')} seeds per design and fleet size, {meta.get('duration')} simulated seconds "
        "each, lockstep, in process (the same runs as over Zenoh: tests/integration). Seeds are "
        "paired: a seed gives "
        "every design, and the ghosts, the same bag arrivals. "
        + (
            f"The learners start from the tables of a warm-up run of {meta.get('warmup')} simulated seconds "
            f"on the same scenario and fleet size with seed {meta.get('warmup_seed')} (none of the measured "
            "seeds; each measured run starts from those tables afresh)"
            if meta.get("warmup") and learners_run
            else (
                "Every design starts from empty tables (no warm-up)"
                if learners_run
                else "No design learns (no warm-up)"
            )
        )
        + ". Wait is on. Intervals are 95% "
        f"(t over seeds; the knee's by a bootstrap of the seeds, {BOOTSTRAP:,} resamples).",
        "",
        "Designs: "
        + "; ".join(DESIGN_TEXT[d] for d in meta.get("designs", CARRIERS) if d in DESIGN_TEXT)
        + ". Ghosts follow the routes at the carts' "
        "speed through one another: the free-flow limit. Congestion loss = 1 - throughput / the ghosts' "
        "throughput at the same size and seed. The knee: the smallest size past which the next adds less "
        f"than {KNEE_GAIN:.0%} throughput. Contacts, stuck cart-seconds and deadlocks are per simulated "
        'hour (docs/formats.md, "Contacts, stuck carts and deadlocks"); contacts and deadlocks are 0 under '
        "`--contact pass`.",
        "",
        *(
            [
                "Not run here: "
                + ", ".join(f"`{d}`" for d in CARRIERS if d not in meta["designs"])
                + " (`--designs` chose the others).",
                "",
            ]
            if "designs" in meta and set(meta["designs"]) != set(CARRIERS)
            else []
        ),
        f"Contact: `{meta.get('contact', 'pass')}` "
        + (
            "(carts are solid: they cannot pass through obstacles, walls, the border or one another; "
            'docs/baggage.md, "Contact"), the scenarios\' default.'
            if meta.get("contact") == "block"
            else "(carts move through one another and through walls, as in the paper's world)."
        ),
        "",
        "## Findings",
        "",
    ]
    lines += [f"- {x}" for x in fig.get("findings", [])]
    if learners_run:
        lines += [
            "",
            "What was measured to explain the learners' shortfall (in runs of their own, not this "
            "experiment's): docs/baggage.md, \"Who drives\" (the shaping's offset against its progress term, "
            "the share of decisions spent waiting, Wait off, the delivery reward).",
        ]
    for tag, by in fig["scenarios"].items():
        lines += ["", f"## {tag}", ""]
        if f"throughput_{slug(tag)}.png" in plots:
            lines += [
                f"![throughput and congestion loss against carts, {tag}](throughput_{slug(tag)}.png)",
                "",
            ]
        if f"delivery_{slug(tag)}.png" in plots:
            lines += [f"![delivery times at the ghosts' knee, {tag}](delivery_{slug(tag)}.png)", ""]
        if tag == HEATMAP_SCENARIO and f"heatmap_{tag}.png" in plots:
            lines += [
                "Where carts collided and waited: one recorded run of each design (seed 1) at the ghosts' "
                "knee, every snapshot counted (as `fleet video --heatmap` counts).",
                "",
                f"![heatmap of collisions and waits, {tag}](heatmap_{tag}.png)",
                "",
            ]
        lines += [
            "Ghosts against the free flow on paper (`fleet.baggage.ghosts.free_flow_per_hour`): "
            "the fleet's rate "
            "(carts x 3600 s / the mean cycle along the routes) and the arrival rate, the lower of the two; "
            "*of what could go* is the ghosts' throughput over the lower of the bags that came in "
            "the run and the "
            "fleet's rate (bags that arrive in a run's last cycle cannot be delivered in it).",
            "",
            "| carts | ghosts, bags/h | free flow on paper | fleet's rate on paper "
            "| bags arrived, per hour | "
            "ghosts: of what could go |",
            "|---|---|---|---|---|---|",
        ]
        for n, g in by["ghosts"].items():
            fl = g.get("fleet_limit")
            lines.append(
                f"| {n} | {ci_text(g['per_hour'], 1)} | {g['limit']:.1f} | "
                f"{'' if fl is None else f'{fl:.1f}'} | "
                f"{ci_text(g.get('arrived'), 1)} | {ci_text(g.get('share_of_bound'), 3)} |"
            )
        for design, d in by["designs"].items():
            k = d["knee"]
            lines += [
                "",
                f"### {tag}, {design}: knee {_knee(k)}",
                "",
                "| carts | bags/h | congestion loss | delivery p50 s | p95 s | waiting | utilisation | "
                "collisions per delivery (runs with one) | collisions per px | leaves | "
                "contacts per h | stuck cart-s per h | deadlocks per h |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            ]
            for n, r in d["by_carts"].items():
                lines.append(
                    f"| {n} | {ci_text(r['per_hour'], 1)} | {ci_text(r['loss'], 2)} | "
                    f"{ci_text(r['delivery_p50'], 1)} | "
                    f"{ci_text(r['delivery_p95'], 1)} | {ci_text(r['waiting'], 1)} | "
                    f"{ci_text(r['utilisation'], 2)} | "
                    f"{ci_text(r['collisions_per_delivery'], 0)} ({r['runs_with_a_delivery']}) | "
                    f"{ci_text(r['collisions_per_distance'], 3)} | {ci_text(r['leaves'], 1)} | "
                    f"{ci_text(r.get('contacts_per_hour'), 0)} | "
                    f"{ci_text(r.get('stuck_seconds_per_hour'), 0)} | "
                    f"{ci_text(r.get('deadlocks_per_hour'), 1)} |"
                )
    lines += [
        "",
        f"Wall time {meta.get('wall_seconds')} s, {meta.get('runs')} runs ({meta.get('ran')} run, "
        f"{meta.get('resumed')} resumed), {meta.get('jobs')} jobs.",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))
