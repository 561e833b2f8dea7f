"""`fleet experiment congestion`: the paper's further work (section 5.1), measured where its area
experiment shows the need: 25 agents and 250 obstacles at the 100%, 55% and 23.4% areas of
Table 2, 300 s, Wait enabled (an agent that gives way waits).

Designs: the paper's two approaches, the cardinal approach with 81 states (3 levels: none / a
few / many) and with the second sensor (agents told from obstacles: 81 states too); each
alone, with agent-to-agent negotiation, with the mediator, and with both; and the random
policy. In process: negotiation and the mediator are the same rules as over Zenoh
(``NegotiationBus``, the mediator's ``Mediator`` on the snapshots a Zenoh world publishes), so
runs are deterministic; tests/integration/ runs them as real processes.

The figures (``congestion_figures``), per area and condition: collisions, collisions per px,
distance (a fleet that stands still has few collisions), messages per agent per tick, CPU per
agent, each with its 95% interval; per seed, each condition over the paper's 16-state cardinal
learners at the same area; and the issue's goal at 23.4%: at least 30% fewer collisions per px
than those learners while travelling at least 90% of their distance.
"""

from __future__ import annotations

import math
from pathlib import Path

from fleet.lab.conditions import AREAS, COORDINATION, DESIGNS, congestion_conditions, names_at  # noqa: F401 (the study's own names)
from fleet.monitor.stats import interval_text, summarize

#: What every design is compared with, and the goal the study set.
BASELINE = "cardinal alone"
GOAL_AREA, GOAL_CPD, GOAL_DISTANCE = "23.4", 0.7, 0.9


def _per_agent_tick(r: dict) -> float:
    s = r["summary"]
    n = s.get("negotiation") or {}
    sent, heard = n.get("intents_sent", 0), n.get("intents_heard", 0)
    advice = (s.get("mediator") or {}).get("advice", 0)
    agent_ticks = s["agent_seconds"] * s["ticks"] / max(s["sim_seconds"], 1e-9) if s.get("agent_seconds") else 0.0
    # each piece of advice is one message to each agent (all listen to the advice key)
    return (sent + heard + advice * s["agents"]) / agent_ticks if agent_ticks else 0.0


def _cpu_ms_per_agent_second(r: dict) -> float:
    s = r["summary"]
    return 1000.0 * s.get("cpu_seconds", 0.0) / s["agents"] / s["sim_seconds"] if s["sim_seconds"] else 0.0


FIGURES = {
    "collisions": lambda r: float(r["summary"]["collisions"]),
    "collisions_per_distance": lambda r: float(r["summary"]["collisions_per_distance"]),
    "distance": lambda r: float(r["summary"]["distance"]),
    "leaves": lambda r: float(r["summary"]["leaves"]),
    "messages_per_agent_tick": _per_agent_tick,
    "cpu_ms_per_agent_second": _cpu_ms_per_agent_second,
    "yields": lambda r: float((r["summary"].get("negotiation") or {}).get("yields", 0)),
    "told_to_wait": lambda r: float((r["summary"].get("mediator") or {}).get("told_to_wait", 0)),
}


def congestion_figures(results: list[dict]) -> dict:
    """Per area, per condition: every figure summarised; the ratios to the baseline per seed;
    the goal's check at 23.4%."""
    by: dict[str, dict[int, dict]] = {}
    for r in results:
        by.setdefault(r["condition"], {})[r["seed"]] = r
    fig: dict = {"areas": [a[0] for a in AREAS], "conditions": names_at("100"), "baseline": BASELINE, "by_area": {}}
    for pct, _, _ in AREAS:
        area: dict = {}
        base = by.get(f"{pct} {BASELINE}", {})
        for name in names_at(pct):
            runs = by.get(f"{pct} {name}", {})
            if not runs:
                continue
            row = {k: summarize([f(r) for r in runs.values()]) for k, f in FIGURES.items()}
            seeds = sorted(set(runs) & set(base))
            for key, out_key in (("collisions_per_distance", "cpd_ratio"), ("distance", "distance_ratio")):
                vals = []
                for sd in seeds:
                    den = FIGURES[key](base[sd])
                    if den:
                        vals.append(FIGURES[key](runs[sd]) / den)
                row[out_key] = summarize(vals)
            area[name] = row
        fig["by_area"][pct] = area
    fig["goal"] = _goal(fig["by_area"].get(GOAL_AREA, {}))
    return fig


def _goal(area: dict) -> dict:
    """The issue's goal at 23.4%: a design (not the random policy) whose collisions per px are at
    most 0.7x the baseline's and whose distance is at least 0.9x, per seed (means); the best such
    (lowest ratio), or the closest attempt."""
    rows = [(name, r) for name, r in area.items() if name != "random" and name != BASELINE
            and r["cpd_ratio"]["mean"] is not None]
    if not rows:
        return {"met": False, "best": None}
    met = [(n, r) for n, r in rows if r["cpd_ratio"]["mean"] <= GOAL_CPD and r["distance_ratio"]["mean"] >= GOAL_DISTANCE]
    pool = met or [(n, r) for n, r in rows if r["distance_ratio"]["mean"] >= GOAL_DISTANCE] or rows
    name, r = min(pool, key=lambda nr: nr[1]["cpd_ratio"]["mean"])
    sure = bool(met) and r["cpd_ratio"]["hi"] is not None and r["cpd_ratio"]["hi"] <= GOAL_CPD \
        and r["distance_ratio"]["lo"] is not None and r["distance_ratio"]["lo"] >= GOAL_DISTANCE
    return {"met": bool(met), "met_with_intervals": sure, "best": name, "cpd_ratio": r["cpd_ratio"],
            "distance_ratio": r["distance_ratio"]}


# ------------------------------------------------------------------------------------ report
def _ci(s: dict, digits: int = 3) -> str:
    return interval_text(s, digits, 100.0)


def write_plots(out: Path, fig: dict) -> list[str]:
    try:
        import matplotlib  # lazy: an optional extra

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # lazy: an optional extra
    except ImportError:
        return []
    made = []
    names = fig["conditions"]
    f, axes = plt.subplots(1, len(fig["areas"]), figsize=(5.2 * len(fig["areas"]), 6.5), sharey=False)
    for ax, pct in zip(axes, fig["areas"]):
        area = fig["by_area"].get(pct, {})
        ys = list(range(len(names)))
        m = [area.get(n, {}).get("collisions_per_distance", {}).get("mean") or math.nan for n in names]
        lo = [area.get(n, {}).get("collisions_per_distance", {}).get("lo") or math.nan for n in names]
        hi = [area.get(n, {}).get("collisions_per_distance", {}).get("hi") or math.nan for n in names]
        err = [[max(0.0, a - b) if a == a and b == b else 0 for a, b in zip(m, lo)],
               [max(0.0, b - a) if a == a and b == b else 0 for a, b in zip(m, hi)]]
        colours = ["#888" if n == "random" else "#c44" if n == BASELINE else "#47a" for n in names]
        ax.barh(ys, m, xerr=err, color=colours, capsize=2)
        ax.set_yticks(ys, names if pct == fig["areas"][0] else [""] * len(names), fontsize=8)
        ax.invert_yaxis()
        ax.set_title(f"{pct}% of the area", fontsize=10)
        ax.set_xlabel("collisions per px (95% interval)")
    f.suptitle("Congestion: collisions per px by design (red: the paper's 16-state cardinal learners)", fontsize=10)
    f.tight_layout()
    f.savefig(out / "congestion_cpd.png", dpi=110)
    plt.close(f)
    made.append("congestion_cpd.png")
    area = fig["by_area"].get(GOAL_AREA, {})
    if area:
        f, ax = plt.subplots(figsize=(7.5, 5.5))
        for n, r in area.items():
            x, y = r["distance_ratio"]["mean"], r["cpd_ratio"]["mean"]
            if x is None or y is None:
                continue
            ax.scatter([x], [y], color="#888" if n == "random" else "#c44" if n == BASELINE else "#47a")
            ax.annotate(n, (x, y), fontsize=7, xytext=(3, 2), textcoords="offset points")
        ax.axhline(GOAL_CPD, color="#2a2", ls="--", lw=1)
        ax.axvline(GOAL_DISTANCE, color="#2a2", ls="--", lw=1)
        ax.set_xlabel("distance / the 16-state cardinal learners' (per seed, mean)")
        ax.set_ylabel("collisions per px / theirs")
        ax.set_title(f"At {GOAL_AREA}% of the area: the goal is the lower right corner (green lines)", fontsize=10)
        f.tight_layout()
        f.savefig(out / "congestion_goal.png", dpi=110)
        plt.close(f)
        made.append("congestion_goal.png")
    return made


def write_report(out: Path, fig: dict, plots: list[str]) -> None:
    meta = fig.get("meta", {})
    g = fig["goal"]
    lines = ["# Congestion: the paper's further work, measured", "",
             "`fleet experiment congestion` (lab/congestion.py): 25 agents, 250 obstacles, at the 100%, 55% and 23.4% "
             f"areas of Table 2, {meta.get('duration', 300):g} s, Wait enabled, {meta.get('repeats')} repeats with "
             "seeds 1..R (paired: the same worlds for every condition of an area), in process (negotiation and the "
             "mediator are the same rules as over Zenoh; see docs/protocol.md).", "",
             "Designs: the paper's approaches (`angle-distance`, `cardinal`: 16 states), `cardinal-81` (3 levels per "
             "partition: none / a few (1-2) / many), `cardinal-sensor` (the second sensor: each partition also says "
             "whether an agent is among its objects; 81 states); each `alone`, with `negotiation` (agent to agent), "
             "with the `mediator`, and with `both`; and the `random` policy.", "",
             "Messages per agent-tick count intents sent and heard and each agent's copy of the mediator's "
             "advice. CPU per agent is the in-process run's whole CPU time (world, learners, negotiation, "
             "mediator) divided by its agents, per simulated second.", "",
             "## The goal", ""]
    if g.get("best") is None:
        lines.append("No run of 23.4% to judge.")
    else:
        verdict = ("**met**" if g["met"] else "**not met**")
        lines.append(f"At 23.4% of the area, at least 30% fewer collisions per px than the paper's 16-state cardinal "
                     f"learners while travelling at least 90% of their distance: {verdict}. "
                     f"{'The design that meets it' if g['met'] else 'The closest attempt'}: **{g['best']}**, "
                     f"collisions per px {_ci(g['cpd_ratio'])} times theirs, distance {_ci(g['distance_ratio'])} "
                     "times theirs (per seed, mean [95% interval]).")
        if g["met"] and not g.get("met_with_intervals"):
            lines.append("Its means meet the goal, but the intervals reach past the thresholds: not sure at 95%.")
    lines.append("")
    for p in plots:
        lines += [f"![{p}]({p})", ""]
    for pct in fig["areas"]:
        area = fig["by_area"].get(pct, {})
        if not area:
            continue
        lines += [f"## {pct}% of the area", "",
                  "| condition | collisions | collisions per px | distance px | x baseline cpd | x baseline distance "
                  "| messages / agent-tick | CPU ms / agent-s | yields | told to wait |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for name, r in area.items():
            lines.append(f"| {name} | {_ci(r['collisions'])} | {_ci(r['collisions_per_distance'])} | "
                         f"{_ci(r['distance'])} | {_ci(r['cpd_ratio'])} | {_ci(r['distance_ratio'])} | "
                         f"{_ci(r['messages_per_agent_tick'])} | {_ci(r['cpu_ms_per_agent_second'])} | "
                         f"{_ci(r['yields'])} | {_ci(r['told_to_wait'])} |")
        lines.append("")
    lines += ["## What helped, and what did not", "", *fig.get("findings", ["(written from the figures above)"]), "",
              f"Runs: {meta.get('runs')}; {meta.get('wall_seconds')} s wall with {meta.get('jobs')} jobs. Files: "
              "runs.csv, figures.json, runs/.", ""]
    (out / "report.md").write_text("\n".join(lines))


def findings(fig: dict) -> list[str]:
    """Plain statements computed from the figures (no number typed by hand)."""
    out = []
    area = fig["by_area"].get(GOAL_AREA, {})
    if BASELINE in area:
        base = area[BASELINE]
        new = [(n, r) for n, r in area.items() if n != "random" and not n.endswith(" alone")
               or n.startswith(("cardinal-81", "cardinal-sensor"))]
        if new:
            fewest = min(new, key=lambda nr: nr[1]["collisions"]["mean"])
            n, r = fewest
            out.append(f"- At {GOAL_AREA}%, the fewest collisions of the new ideas: {n}, "
                       f"{r['collisions']['mean'] / base['collisions']['mean']:.2f}x the baseline's collisions, but at "
                       f"{_ci(r['distance_ratio'])} times its distance, so {_ci(r['cpd_ratio'])} times its collisions "
                       "per px: coordination that makes agents wait cuts collisions by cutting movement.")
            keep = [(n, r) for n, r in new if r["distance_ratio"]["mean"] >= GOAL_DISTANCE]
            if keep:
                n, r = min(keep, key=lambda nr: nr[1]["cpd_ratio"]["mean"])
                out.append(f"- Of the new ideas that keep at least {GOAL_DISTANCE:.0%} of the distance at {GOAL_AREA}%, "
                           f"the lowest collisions per px: {n}, {_ci(r['cpd_ratio'])} times the baseline's, "
                           f"at {_ci(r['distance_ratio'])} times its distance.")
    for pct in fig["areas"]:
        area = fig["by_area"].get(pct, {})
        if BASELINE not in area:
            continue
        base = area[BASELINE]["collisions_per_distance"]["mean"]
        helped = sorted(((n, r) for n, r in area.items() if n not in (BASELINE, "random")),
                        key=lambda nr: nr[1]["cpd_ratio"]["mean"] or math.inf)
        clear_better = [n for n, r in helped if r["cpd_ratio"]["hi"] is not None and r["cpd_ratio"]["hi"] < 1.0]
        clear_worse = [n for n, r in helped if r["cpd_ratio"]["lo"] is not None and r["cpd_ratio"]["lo"] > 1.0]
        best_n, best_r = helped[0]
        out.append(f"- **{pct}%**: the baseline collides {base:.3g} times per px. Lowest: {best_n}, "
                   f"{_ci(best_r['cpd_ratio'])} times the baseline's collisions per px at {_ci(best_r['distance_ratio'])} "
                   f"times its distance. Clearly below the baseline (interval under 1): "
                   f"{', '.join(clear_better) or 'none'}. Clearly above: {', '.join(clear_worse) or 'none'}.")
        for coord in ("negotiation", "mediator", "both"):
            ratios = []
            for d in DESIGNS:
                a, b = area.get(f"{d} {coord}"), area.get(f"{d} alone")
                if a and b and b["collisions_per_distance"]["mean"]:
                    ratios.append(a["collisions_per_distance"]["mean"] / b["collisions_per_distance"]["mean"])
            if ratios:
                out.append(f"  - {coord} over alone, design by design (means): "
                           + ", ".join(f"{d} {x:.2f}x" for d, x in zip(DESIGNS, ratios)))
    return out
