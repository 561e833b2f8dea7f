"""`fleet experiment congestion`: the paper's further work (section 5.1), aimed at what
coordination between agents can fix: 25 agents and 250 obstacles at the 100%, 55% and 23.4%
areas of Table 2, 300 s, Wait enabled.

A collision step is **obstacle-caused** when a static obstacle is closer than the collision
distance, **agent-caused** when only other agents are (the summary's ``obstacle_collisions``
and ``agent_collisions``): coordination can remove only the second kind, so its share is the
**ceiling** of what any design here can do, reported at each area.

Learners (``DESIGNS``): the paper's two approaches, the cardinal approach with 8 partitions
(256 states) and with 3 levels (81 states). Coordination (``COORDINATION``): none; negotiation
whose yield is a Wait; negotiation whose yield is a turn away, with the lower id first or with a
rank that rotates every second, or with the neighbours' intents in the learner's look-ahead; the
mediator that makes all but one of a jam wait; the mediator that steers a jam's agents toward
free space. Every pair at 23.4% of the area, the learners alone at the others; and the random
policy. In process: negotiation and the mediator are the same rules as over Zenoh
(``NegotiationBus``, the mediator's ``Mediator`` on the snapshots a Zenoh world publishes), so
runs are deterministic; tests/integration/ runs them as real processes.

The figures (``congestion_figures``), per area and condition, each with its 95% interval:
collisions by cause, collisions per px, distance (a fleet that stands still has few
collisions), leaves (each respawns at its start: leaving is no way out of a collision count),
messages per agent per tick, CPU per agent; per seed, each condition over the paper's
16-state cardinal learners at the same area. The goal at 23.4%: at most half of those
learners' agent-caused collision steps, with at least 90% of their distance and at most 110%
of their leaves.
"""

from __future__ import annotations

from pathlib import Path

from fleet.lab.conditions import AREAS, COORDINATION, DESIGNS, congestion_conditions, names_at
from fleet.lab.plots import pyplot
from fleet.monitor.stats import interval_text, paired, summarize

__all__ = [
    "AREAS",
    "BASELINE",
    "congestion_conditions",
    "congestion_figures",
    "COORDINATION",
    "DESIGNS",
    "FIGURES",
    "findings",
    "GOAL_AGENT",
    "GOAL_AREA",
    "GOAL_DISTANCE",
    "GOAL_LEAVES",
    "names_at",
    "RATIOS",
    "write_plots",
    "write_report",
]

#: What every design is compared with, and the goal the study set (issue 30): per seed, at most
#: GOAL_AGENT times the baseline's agent-caused collision steps, at least GOAL_DISTANCE times its
#: distance, at most GOAL_LEAVES times its leaves.
BASELINE = "cardinal alone"
GOAL_AREA, GOAL_AGENT, GOAL_DISTANCE, GOAL_LEAVES = "23.4", 0.5, 0.9, 1.1


def _per_agent_tick(r: dict) -> float:
    s = r["summary"]
    n = s.get("negotiation") or {}
    sent, heard = n.get("intents_sent", 0), n.get("intents_heard", 0)
    advice = (s.get("mediator") or {}).get("advice", 0)
    agent_ticks = (
        s["agent_seconds"] * s["ticks"] / max(s["sim_seconds"], 1e-9) if s.get("agent_seconds") else 0.0
    )
    # each piece of advice is one message to each agent (all listen to the advice key)
    return (sent + heard + advice * s["agents"]) / agent_ticks if agent_ticks else 0.0


def _cpu_ms_per_agent_second(r: dict) -> float:
    s = r["summary"]
    return 1000.0 * s.get("cpu_seconds", 0.0) / s["agents"] / s["sim_seconds"] if s["sim_seconds"] else 0.0


def _agent_share(r: dict) -> float:
    s = r["summary"]
    return s.get("agent_collisions", 0) / s["collisions"] if s["collisions"] else 0.0


FIGURES = {
    "collisions": lambda r: float(r["summary"]["collisions"]),
    "agent_collisions": lambda r: float(r["summary"].get("agent_collisions", 0)),
    "obstacle_collisions": lambda r: float(r["summary"].get("obstacle_collisions", 0)),
    "agent_share": _agent_share,
    "collisions_per_distance": lambda r: float(r["summary"]["collisions_per_distance"]),
    "distance": lambda r: float(r["summary"]["distance"]),
    "leaves": lambda r: float(r["summary"]["leaves"]),
    "messages_per_agent_tick": _per_agent_tick,
    "cpu_ms_per_agent_second": _cpu_ms_per_agent_second,
    "yields": lambda r: float((r["summary"].get("negotiation") or {}).get("yields", 0)),
    "told_to_wait": lambda r: float((r["summary"].get("mediator") or {}).get("told_to_wait", 0)),
    "steered": lambda r: float((r["summary"].get("mediator") or {}).get("steered", 0)),
}
#: The per-seed ratios to the baseline: figure -> its key in a condition's row.
RATIOS = {
    "collisions_per_distance": "cpd_ratio",
    "distance": "distance_ratio",
    "agent_collisions": "agent_ratio",
    "leaves": "leaves_ratio",
    "collisions": "collisions_ratio",
}


def congestion_figures(results: list[dict]) -> dict:
    """Per area, per condition: every figure summarised; the ratios to the baseline per seed;
    the goal's check at 23.4%."""
    by: dict[str, dict[int, dict]] = {}
    for r in results:
        by.setdefault(r["condition"], {})[r["seed"]] = r
    fig: dict = {
        "areas": [a[0] for a in AREAS],
        "conditions": names_at("100"),
        "baseline": BASELINE,
        "by_area": {},
    }
    for pct, _, _ in AREAS:
        area: dict = {}
        base = by.get(f"{pct} {BASELINE}", {})
        for name in names_at(pct):
            runs = by.get(f"{pct} {name}", {})
            if not runs:
                continue
            row = {k: summarize([f(r) for r in runs.values()]) for k, f in FIGURES.items()}
            for key, out_key in RATIOS.items():
                row[out_key] = _ratios(runs, base, key)
            # and over the same learner alone (what the coordination itself did)
            own = next(
                (
                    by.get(f"{pct} {d} alone", {})
                    for d in DESIGNS
                    for c in COORDINATION
                    if c != "alone" and name == f"{d} {c}"
                ),
                {},
            )
            if own:
                row["own"] = {out_key: _ratios(runs, own, key) for key, out_key in RATIOS.items()}
            area[name] = row
        fig["by_area"][pct] = area
    fig["ceiling"] = {
        pct: fig["by_area"][pct][BASELINE]["agent_share"]
        for pct in fig["areas"]
        if BASELINE in fig["by_area"].get(pct, {})
    }
    fig["goal"] = _goal(fig["by_area"].get(GOAL_AREA, {}))
    fig["goal_own"] = _goal({n: r["own"] for n, r in fig["by_area"].get(GOAL_AREA, {}).items() if "own" in r})
    return fig


def _ratios(runs: dict, base: dict, key: str) -> dict:
    """Per seed, a figure of ``runs`` over the same seed's of ``base`` (seeds both ran; none where
    ``base``'s is 0), summarised."""
    f = FIGURES[key]
    return paired(runs, base, lambda r, b: f(r) / f(b) if f(b) else None)


def _keeps_moving(r: dict) -> bool:
    """The goal's side conditions, on means: the distance kept and the leaves bounded."""
    return r["distance_ratio"]["mean"] >= GOAL_DISTANCE and r["leaves_ratio"]["mean"] <= GOAL_LEAVES


def _goal(area: dict) -> dict:
    """The goal at 23.4%: a design (not the random policy) with at most GOAL_AGENT times the
    baseline's agent-caused collision steps, at least GOAL_DISTANCE times its distance and at
    most GOAL_LEAVES times its leaves, per seed (means); the best such (fewest agent-caused
    collision steps), or the closest attempt among those that keep moving (or among all)."""
    rows = [
        (name, r)
        for name, r in area.items()
        if name != "random"
        and name != BASELINE
        and r["agent_ratio"]["mean"] is not None
        and r["distance_ratio"]["mean"] is not None
        and r["leaves_ratio"]["mean"] is not None
    ]
    if not rows:
        return {"met": False, "best": None}
    met = [(n, r) for n, r in rows if r["agent_ratio"]["mean"] <= GOAL_AGENT and _keeps_moving(r)]
    pool = met or [(n, r) for n, r in rows if _keeps_moving(r)] or rows
    name, r = min(pool, key=lambda nr: nr[1]["agent_ratio"]["mean"])
    sure = (
        bool(met)
        and None not in (r["agent_ratio"]["hi"], r["distance_ratio"]["lo"], r["leaves_ratio"]["hi"])
        and r["agent_ratio"]["hi"] <= GOAL_AGENT
        and r["distance_ratio"]["lo"] >= GOAL_DISTANCE
        and r["leaves_ratio"]["hi"] <= GOAL_LEAVES
    )
    return {
        "met": bool(met),
        "met_with_intervals": sure,
        "best": name,
        "agent_ratio": r["agent_ratio"],
        "distance_ratio": r["distance_ratio"],
        "leaves_ratio": r["leaves_ratio"],
        "cpd_ratio": r["cpd_ratio"],
    }


# ------------------------------------------------------------------------------------ report
def write_plots(out: Path, fig: dict) -> list[str]:
    plt = pyplot()
    if plt is None:
        return []
    made = []
    areas = [p for p in fig["areas"] if fig["by_area"].get(p)]
    f, axes = plt.subplots(1, len(areas), figsize=(4.5 * len(areas), 7.5), squeeze=False)
    for ax, pct in zip(axes[0], areas):
        area = fig["by_area"][pct]
        names = list(area)
        ys = list(range(len(names)))
        obs = [area[n]["obstacle_collisions"]["mean"] or 0.0 for n in names]
        agt = [area[n]["agent_collisions"]["mean"] or 0.0 for n in names]
        ax.barh(ys, obs, color="#bbb", label="obstacle-caused")
        ax.barh(
            ys,
            agt,
            left=obs,
            color=["#c44" if n == BASELINE else "#47a" for n in names],
            label="agent-caused",
        )
        ax.set_yticks(ys, names, fontsize=7)
        ax.invert_yaxis()
        ax.set_title(f"{pct}% of the area", fontsize=10)
        ax.set_xlabel("collision steps per run (mean)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    f.suptitle(
        "Collision steps by cause: grey, a static obstacle that close (no coordination removes it); "
        "colour, only agents",
        fontsize=9,
    )
    f.tight_layout()
    f.savefig(out / "congestion_causes.png", dpi=110)
    plt.close(f)
    made.append("congestion_causes.png")
    area = fig["by_area"].get(GOAL_AREA, {})
    if area:
        f, ax = plt.subplots(figsize=(8, 6))
        for n, r in area.items():
            x, y, lv = r["distance_ratio"]["mean"], r["agent_ratio"]["mean"], r["leaves_ratio"]["mean"]
            if x is None or y is None:
                continue
            colour = (
                "#888"
                if n == "random"
                else "#c44"
                if n == BASELINE
                else "#47a"
                if (lv or 0) <= GOAL_LEAVES
                else "#e90"
            )
            ax.scatter([x], [y], color=colour)
            ax.annotate(n, (x, y), fontsize=6, xytext=(3, 2), textcoords="offset points")
        ax.axhline(GOAL_AGENT, color="#2a2", ls="--", lw=1)
        ax.axvline(GOAL_DISTANCE, color="#2a2", ls="--", lw=1)
        ax.set_xlabel("distance / the 16-state cardinal learners' (per seed, mean)")
        ax.set_ylabel("agent-caused collision steps / theirs")
        ax.set_title(
            f"At {GOAL_AREA}% of the area the goal is the lower right corner (green lines); orange: more "
            f"than {GOAL_LEAVES:.0%} of their leaves",
            fontsize=9,
        )
        f.tight_layout()
        f.savefig(out / "congestion_goal.png", dpi=110)
        plt.close(f)
        made.append("congestion_goal.png")
    return made


def write_report(out: Path, fig: dict, plots: list[str]) -> None:
    meta = fig.get("meta", {})
    g = fig["goal"]
    lines = [
        "# Congestion: what coordination between agents can fix, measured",
        "",
        "`fleet experiment congestion` (lab/congestion.py): 25 agents, 250 obstacles, at the 100%, 55% and "
        f"23.4% areas of Table 2, {meta.get('duration', 300):g} s, Wait enabled, {meta.get('repeats')} "
        "repeats with seeds 1..R (paired: the same worlds for every condition of an area), in process "
        "(negotiation and the "
        "mediator are the same rules as over Zenoh; see docs/protocol.md).",
        "",
        "A collision step is **obstacle-caused** when a static obstacle (random, border) is closer than the "
        "collision distance, **agent-caused** when only other agents are. Coordination between agents can "
        "remove only the second kind: its share is the ceiling of every design here.",
        "",
        "Learners: the paper's approaches (`angle-distance`, `cardinal`: 16 states), "
        "`cardinal-8` (8 partitions: "
        "256 states), `cardinal-81` (3 levels per partition, none / a few (1-2) / many: 81 states). "
        "Coordination: `alone`; `negotiation` (agent to agent, the lower id first, the yield a Wait); `turn` "
        "(the yield a turn away from the neighbour's path: the agent keeps moving); `turn rotating` (the "
        "same, first by a rank drawn afresh every second, so nobody gives way for ever); `intents` (`turn`, "
        "and the neighbours' intents in the learner's look-ahead as predicted obstacles, so that it "
        "learns from them); "
        "`mediator` (in a jam one "
        "agent goes, the others wait); `steer` (the mediator heads every agent of a jam straight out of it). "
        "Every pair at 23.4%, the learners alone at the other areas; and the `random` policy.",
        "",
        "Messages per agent-tick count intents sent and heard and each agent's copy of the mediator's "
        "advice. CPU per agent is the in-process run's whole CPU time (world, learners, negotiation, "
        "mediator) divided by its agents, per simulated second.",
        "",
        "## The ceiling: the share of agent-caused collision steps",
        "",
        "| area | " + " | ".join(n for n in names_at("100")) + " |",
        "|---|" + "---|" * len(names_at("100")),
    ]
    for pct in fig["areas"]:
        area = fig["by_area"].get(pct, {})
        lines.append(
            f"| {pct}% | "
            + " | ".join(interval_text(area[n]["agent_share"]) if n in area else "" for n in names_at("100"))
            + " |"
        )
    lines += ["", "## The goal", ""]
    if g.get("best") is None:
        lines.append("No run of 23.4% to judge.")
    else:
        lines += [_goal_text(g, "the paper's 16-state cardinal learners'"), ""]
        met = [
            n
            for n, r in fig["by_area"].get(GOAL_AREA, {}).items()
            if n not in ("random", BASELINE)
            and r["agent_ratio"]["mean"] is not None
            and r["agent_ratio"]["mean"] <= GOAL_AGENT
            and _keeps_moving(r)
        ]
        if met:
            lines += [f"Conditions whose means meet it: {', '.join(met)}.", ""]
        lonely = [n for n in met if n.endswith(" alone")]
        if lonely:
            shares = ", ".join(
                f"{n} {interval_text(fig['by_area'][GOAL_AREA][n]['agent_share'])}" for n in lonely
            )
            lines += [
                f"Among them, with no coordination at all: {', '.join(lonely)}. Their share of agent-caused "
                f"collision steps ({shares}, against the baseline's "
                f"{interval_text(fig['by_area'][GOAL_AREA][BASELINE]['agent_share'])}) says why: their "
                "collisions are "
                "with static obstacles. Met this way, the goal measures a choice of learner, not what "
                "coordination does; the next paragraph judges coordination alone.",
                "",
            ]
        own = fig.get("goal_own") or {}
        if own.get("best") is not None:
            lines += [
                "The same goal for what coordination itself does, each design over **the same learners "
                "alone** (seed by seed): " + _goal_text(own, "the same learners'"),
                "",
            ]
    for p in plots:
        lines += [f"![{p}]({p})", ""]
    for pct in fig["areas"]:
        area = fig["by_area"].get(pct, {})
        if not area:
            continue
        lines += [
            f"## {pct}% of the area",
            "",
            "| condition | collisions | agent-caused | x baseline agent-caused | x alone agent-caused "
            "| collisions per px | x baseline cpd "
            "| distance px | x baseline distance | leaves | x baseline leaves | messages / agent-tick "
            "| CPU ms / agent-s | yields | told to wait | steered |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for name, r in area.items():
            alone = interval_text(r["own"]["agent_ratio"]) if "own" in r else ""
            lines.append(
                f"| {name} | {interval_text(r['collisions'])} | {interval_text(r['agent_collisions'])} "
                f"| {interval_text(r['agent_ratio'])} | "
                f"{alone} | "
                f"{interval_text(r['collisions_per_distance'])} | {interval_text(r['cpd_ratio'])} | "
                f"{interval_text(r['distance'])} | "
                f"{interval_text(r['distance_ratio'])} | {interval_text(r['leaves'])} | "
                f"{interval_text(r['leaves_ratio'])} | "
                f"{interval_text(r['messages_per_agent_tick'])} | "
                f"{interval_text(r['cpu_ms_per_agent_second'])} | "
                f"{interval_text(r['yields'])} | {interval_text(r['told_to_wait'])} | "
                f"{interval_text(r['steered'])} |"
            )
        lines.append("")
    lines += [
        "## What helped, and what did not",
        "",
        *fig.get("findings", ["(written from the figures above)"]),
        "",
        f"Runs: {meta.get('runs')}; {meta.get('wall_seconds')} s wall with {meta.get('jobs')} jobs."
        + (f" {meta['note']}" if meta.get("note") else "")
        + " Files: runs.csv, figures.json, runs/.",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))


def _goal_text(g: dict, whose: str) -> str:
    verdict = "**met**" if g["met"] else "**not met**"
    out = (
        f"At {GOAL_AREA}% of the area, at most {GOAL_AGENT:.0%} of {whose} agent-caused "
        "collision steps while "
        f"keeping at least {GOAL_DISTANCE:.0%} of their distance and at most {GOAL_LEAVES:.0%} of their "
        f"leaves: {verdict}. {'The best design that meets it' if g['met'] else 'The closest attempt'}: "
        f"**{g['best']}**, agent-caused collision steps {interval_text(g['agent_ratio'])} times theirs, "
        "distance "
        f"{interval_text(g['distance_ratio'])}, leaves {interval_text(g['leaves_ratio'])}, collisions per px "
        f"{interval_text(g['cpd_ratio'])} "
        "(per seed, mean [95% interval])."
    )
    if g["met"] and not g.get("met_with_intervals"):
        out += " Its means meet the goal, but the intervals reach past a threshold: not sure at 95%."
    elif g["met"]:
        out += " Its intervals are inside the thresholds too."
    return out


def findings(fig: dict) -> list[str]:
    """Plain statements computed from the figures (no number typed by hand)."""
    out = []
    for pct, share in fig.get("ceiling", {}).items():
        if share.get("mean") is not None:
            out.append(
                f"- At {pct}%, {interval_text(share)} of the baseline's collision steps are agent-caused: "
                "no coordination "
                f"between agents can remove more than that share of its collisions."
            )
    area = fig["by_area"].get(GOAL_AREA, {})
    if BASELINE in area:
        rows = [
            (n, r)
            for n, r in area.items()
            if n not in (BASELINE, "random") and r["agent_ratio"]["mean"] is not None
        ]
        if rows:
            n, r = min(rows, key=lambda nr: nr[1]["agent_ratio"]["mean"])
            out.append(
                f"- At {GOAL_AREA}%, the fewest agent-caused collision steps: {n}, "
                f"{interval_text(r['agent_ratio'])} "
                f"times the baseline's, at {interval_text(r['distance_ratio'])} times its distance and "
                f"{interval_text(r['leaves_ratio'])} times its leaves."
            )
            moving = [(n, r) for n, r in rows if _keeps_moving(r)]
            if moving:
                n, r = min(moving, key=lambda nr: nr[1]["agent_ratio"]["mean"])
                out.append(
                    f"- Of the designs that keep at least {GOAL_DISTANCE:.0%} of the distance and at most "
                    f"{GOAL_LEAVES:.0%} of the leaves, the fewest agent-caused collision steps: {n}, "
                    f"{interval_text(r['agent_ratio'])} times the baseline's."
                )
        own = fig.get("goal_own") or {}
        if own.get("best") is not None and not own["met"]:
            kept = own["agent_ratio"]["mean"]
            more = sorted(
                (r["own"]["agent_ratio"]["mean"], n, r["own"])
                for n, r in area.items()
                if "own" in r
                and r["own"]["agent_ratio"]["mean"] is not None
                and r["own"]["agent_ratio"]["mean"] < kept
            )
            if more:
                out.append(
                    "- Over their own learners, the most that coordination removed within the "
                    "goal's bounds is "
                    f"{1 - kept:.0%} of the agent-caused collision steps ({own['best']}). The designs that "
                    "removed more broke a bound: "
                    + "; ".join(
                        f"{n} {x:.2f}x at {o['distance_ratio']['mean']:.2f}x the distance and "
                        f"{o['leaves_ratio']['mean']:.2f}x the leaves"
                        for x, n, o in more
                    )
                    + f" (bounds: at least {GOAL_DISTANCE:.2f}x the distance, at most {GOAL_LEAVES:.2f}x the "
                    "leaves)."
                )
        for coord in COORDINATION:
            if coord == "alone":
                continue
            ratios = []
            for d in DESIGNS:
                a, b = area.get(f"{d} {coord}"), area.get(f"{d} alone")
                if a and b and b["agent_collisions"]["mean"]:
                    ratios.append(
                        (
                            d,
                            a["agent_collisions"]["mean"] / b["agent_collisions"]["mean"],
                            a["distance"]["mean"] / b["distance"]["mean"] if b["distance"]["mean"] else 0.0,
                        )
                    )
            if ratios:
                out.append(
                    f"  - {coord} over alone at {GOAL_AREA}%, learner by learner (means: "
                    "agent-caused collision "
                    "steps, distance): " + ", ".join(f"{d} {x:.2f}x, {y:.2f}x" for d, x, y in ratios)
                )
    for pct in fig["areas"]:
        area = fig["by_area"].get(pct, {})
        if BASELINE not in area:
            continue
        better = [
            n
            for n, r in area.items()
            if n not in (BASELINE, "random")
            and r["agent_ratio"]["hi"] is not None
            and r["agent_ratio"]["hi"] < 1.0
        ]
        out.append(
            f"- **{pct}%**: clearly fewer agent-caused collision steps than the baseline (interval under 1): "
            f"{', '.join(better) or 'none'}."
        )
    return out
