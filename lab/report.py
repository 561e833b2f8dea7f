"""report.md for `fleet experiment`: the paper beside us (the plots: lab/plots.py).

Every verdict in the report is computed from the measured figures; the explanations of
why figures differ are the set-up differences documented in docs/paper.md.
"""

from __future__ import annotations

import platform
from pathlib import Path

from fleet.lab.conditions import MOVERS, SCALES
from fleet.lab.fmt import signed_percent, verdict
from fleet.lab.plots import other_learner, write_plots  # (write_plots: the report's pair)
from fleet.lab.report_area import area_section, wait_closer
from fleet.monitor.stats import bounds_text, change_text, ci_text, mean_std_text, ratio_text

__all__ = ["SHARE_NOTE", "write_plots", "write_report"]

#: What the reports' agent-caused share is (lab/experiment.py ``_agent_share``).
SHARE_NOTE = (
    "*Agent-caused share*: of a run's collision steps, those with only other agents within the collision "
    "distance (no static obstacle, random, border or wall, that close): what coordination between agents "
    "could remove; the mean over runs with its 95% interval."
)


def _share(s: dict | None) -> str:
    return "" if not s or s.get("mean") is None else f"{s['mean']:.3f} [{s['lo']:.3f}, {s['hi']:.3f}]"


def _border(fig: dict, plots: list[str]) -> list[str]:
    b = fig["border"]
    sh = b.get("agent_share") or {}
    L = [
        "## Border: agents leaving the scene (Fig. 9)",
        "",
        "25 agents, 250 obstacles, Wait disabled, with and without the border of obstacles.",
        "",
        "| condition | paper | ours: leaves | 95% CI | agent-caused share of collision steps |",
        "|---|---|---|---|---|",
        f"| with border, learning | 154.4 | {mean_std_text(b['leaves_with_border'])} "
        f"| {bounds_text(b['leaves_with_border'])} | "
        f"{_share(sh.get('border'))} |",
        f"| without border, learning | more than 250 | {mean_std_text(b['leaves_without_border'])} | "
        f"{bounds_text(b['leaves_without_border'])} | {_share(sh.get('no-border'))} |",
        f"| with border, random policy | | {mean_std_text(b['random_leaves_with_border'])} | "
        f"{bounds_text(b['random_leaves_with_border'])} | {_share(sh.get('border random'))} |",
        f"| without border, random policy | | {mean_std_text(b['random_leaves_without_border'])} | "
        f"{bounds_text(b['random_leaves_without_border'])} | {_share(sh.get('no-border random'))} |",
        "",
        SHARE_NOTE,
        "",
    ]
    if "border_leaves.png" in plots:
        L += ["![cumulative leaves](border_leaves.png)", ""]
    w, wo, rw = b["leaves_with_border"], b["leaves_without_border"], b["random_leaves_with_border"]
    L += [
        "- "
        + verdict(
            w["hi"] < wo["lo"],
            f"with the border, learning agents leave less than without it: {ci_text(w, 1)} against "
            f"{ci_text(wo, 1)} (the intervals do not overlap), as in the paper.",
            f"the border does not clearly reduce leaves here: {ci_text(w, 1)} against {ci_text(wo, 1)} "
            "(the intervals overlap).",
        ),
        f"- Ratio with/without: ours {w['mean'] / wo['mean']:.2f}, paper at most {154.4 / 250:.2f}."
        if wo["mean"]
        else "",
        "- "
        + verdict(
            w["hi"] < rw["lo"],
            f"with the border, learning agents leave less than random ones ({ci_text(w, 1)} against "
            f"{ci_text(rw, 1)}): they learned to steer away from it.",
            f"with the border, learning agents do not clearly leave less than random ones "
            f"({ci_text(w, 1)} against {ci_text(rw, 1)}).",
        ),
        "",
    ]
    return L


def _movers(sens: dict, ap: dict, area: dict | None = None) -> str:
    """Every reading and setting whose effect the runs measure, with its figure."""
    out = []
    for name in ("angle-distance", "cardinal"):
        row = sens.get(name) or {}
        for reading in MOVERS:
            ch = row.get(f"{reading} change_pct")
            if ch and ch.get("mean") is not None:
                out.append(f"{reading} for {name} {ch['mean']:+.0f}% [{ch['lo']:+.0f}%, {ch['hi']:+.0f}%]")
    base = {n: (ap.get(n) or {}).get("mean") for n in ("angle-distance", "cardinal")}
    for name in ("angle-distance", "cardinal"):
        w = ap.get(f"{name} wait-156") or {}
        if w.get("mean") and base[name]:
            r = (ap.get("ratio_to_random") or {}).get(f"{name} wait-156") or {}
            vs = f", {r['mean']:.2f}x random [{r['lo']:.2f}, {r['hi']:.2f}]" if r.get("mean") else ""
            out.append(
                f"the 156-tick Wait (the paper's 1.25 s) for {name} {w['mean'] / base[name]:.2f}x the "
                f"10-tick one's{vs}"
            )
    g = ap.get("cardinal geometric") or {}
    if g.get("mean") and base["cardinal"]:
        out.append(f"the geometric look-ahead for cardinal {g['mean'] / base['cardinal']:.1f}x the paper's")
    w = (area or {}).get("wait") or {}
    if w.get("increase_pct"):
        wi, oi = w["increase_pct"], area["increase_pct"]
        out.append(
            f"Wait in the area experiment: the increases over 100% {signed_percent(wi.get('55'))} and "
            f"{signed_percent(wi.get('23.4'))} with it, {signed_percent(oi.get('55'))} and "
            f"{signed_percent(oi.get('23.4'))} without"
        )
    return "; ".join(out) + "." if out else "none measured."


def _seconds(fig: dict, experiment: str) -> str:
    d = (fig.get("meta", {}).get("durations") or {}).get(experiment)
    return f"{d:g} s" if d else "the experiment's duration"


def _learners(fig: dict, plots: list[str]) -> list[str]:
    ap = fig["approaches"]
    rs = ap.get("ratio_to_sarsa") or {}
    rnd = ap.get("ratio_to_random") or {}
    names = [n for n in ap.get("order", []) if n in ap and other_learner(n)]
    if not names:
        return []
    L = [
        "## Other learners on the same worlds",
        "",
        "The approaches experiment's set-up (10-tick Wait), with Q-learning and Expected SARSA (`--learner`, "
        "docs/learners.md) in place of SARSA: the same look-ahead (Algorithm 1), rewards, r, alpha and "
        "gamma, only the update's target differs. *vs SARSA* and *vs random* are per-seed ratios of "
        "collisions per px "
        "(the same worlds), with their 95% intervals.",
        "",
        "| approach | learner | collisions per px | 95% CI | vs SARSA | vs random |",
        "|---|---|---|---|---|---|",
    ]
    for a in ("angle-distance", "cardinal"):
        if a in ap:
            L.append(
                f"| {a} | sarsa | {mean_std_text(ap[a], 3)} | {bounds_text(ap[a], 3)} | — | "
                f"{ratio_text(rnd.get(a))} |"
            )
        for n in names:
            if n.startswith(a + " "):
                L.append(
                    f"| {a} | {n.rsplit(' ', 1)[1]} | {mean_std_text(ap[n], 3)} | {bounds_text(ap[n], 3)} | "
                    f"{ratio_text(rs.get(n))} "
                    f"| {ratio_text(rnd.get(n))} |"
                )
    L.append("")
    if "learners_cpd.png" in plots:
        L += ["![learners](learners_cpd.png)", ""]
    for n in names:
        r = rs.get(n)
        if not r or r.get("mean") is None:
            continue
        a, lr = n.rsplit(" ", 1)
        if r["hi"] < 1.0:
            verdict = "collides less than SARSA"
        elif r["lo"] > 1.0:
            verdict = "collides more than SARSA"
        else:
            verdict = "is not told apart from SARSA"
        L.append(f"- {a}, {lr}: {verdict} ({ratio_text(r)} its collisions per px, seed by seed).")
    L.append("")
    return L


def _approaches(fig: dict, plots: list[str]) -> list[str]:
    ap = fig["approaches"]
    names = [n for n in ap.get("order", []) if n in ap and not other_learner(n)] or [
        n for n in ("angle-distance", "cardinal", "cardinal geometric", "random") if n in ap
    ]
    paper = {"angle-distance": "0.337", "cardinal": "0.072"}
    share = ap.get("wait_share") or {}
    ratio = ap.get("ratio_to_random") or {}
    neg = ap.get("negative_rewards") or {}
    cps = ap.get("collisions_per_agent_second") or {}
    L = [
        "## The two approaches: collisions per distance, and memory",
        "",
        f"20 agents, 200 obstacles, Wait enabled, default size, {_seconds(fig, 'approaches')}. `wait-156` "
        "conditions freeze a Wait "
        "for 156 ticks (1250 ms at 125 Hz) instead of 10 (docs/paper.md, interpretation 13). *vs random* is "
        "the learners' collisions per px over the random policy's, seed by seed (the same worlds), with its "
        "95% interval.",
        "",
        "| condition | paper | collisions per px | 95% CI | vs random | paper's count (negative rewards) | "
        "collisions per agent-second | Wait share | agent-caused share |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    agents = ap.get("agent_share") or {}
    for n in names:
        ws = share.get(n) or {}
        wait = "" if ws.get("mean") is None else f"{ws['mean']:.0%}"
        vs = ratio_text(ratio.get(n)) if n in ratio else ""
        L.append(
            f"| {n} | {paper.get(n, '')} | {mean_std_text(ap[n], 3)} | {bounds_text(ap[n], 3)} | {vs} "
            f"| {mean_std_text(neg.get(n), 0)} | {mean_std_text(cps.get(n), 3)} | {wait} | "
            f"{_share(agents.get(n))} |"
        )
    L += ["", SHARE_NOTE]
    L.append("")
    if "approaches_cpd.png" in plots:
        L += ["![collisions per distance](approaches_cpd.png)", ""]
    ad, ca, rnd = ap["angle-distance"], ap["cardinal"], ap["random"]
    L += [
        "- "
        + verdict(
            ca["hi"] < ad["lo"],
            f"the cardinal approach collides less per px than the angle-distance one, with 16 states "
            f"against 500: {ci_text(ca)} against {ci_text(ad)}, as in the paper.",
            f"the cardinal approach is not clearly better than the angle-distance one here: "
            f"{ci_text(ca)} against {ci_text(ad)}.",
        ),
        f"- Ratio angle-distance / cardinal: ours {ad['mean'] / ca['mean']:.1f}x, paper {0.337 / 0.072:.1f}x."
        if ca["mean"]
        else "",
    ]
    for n in ("angle-distance", "cardinal"):
        r = ratio.get(n)
        st = ap[n]
        if r and r.get("mean") is not None:
            L.append(
                "- "
                + verdict(
                    st["hi"] < rnd["lo"] and r["hi"] <= 1.0,
                    f"the {n} learners beat the random policy: {ci_text(st)} against {ci_text(rnd)} "
                    "collisions per px, "
                    f"{ratio_text(r)} its figure seed by seed.",
                    f"the {n} learners do not clearly beat the random policy: {ci_text(st)} against "
                    f"{ci_text(rnd)} "
                    f"({ratio_text(r)} seed by seed).",
                )
            )
    tag = next((n.split(" ", 1)[1] for n in names if n.startswith("angle-distance wait-")), None)
    if tag:
        for n in ("angle-distance", "cardinal"):
            long, r = ap.get(f"{n} {tag}"), ratio.get(f"{n} {tag}")
            if long and r and r.get("mean") is not None:
                beats = "beat" if r["hi"] < 1.0 else "do not clearly beat"
                L.append(
                    f"- With {tag}: the {n} learners collide {ci_text(long)} per px (with a 10-tick Wait "
                    f"{ci_text(ap[n])}); they {beats} the random policy with the same Wait ({ratio_text(r)} "
                    "its figure)."
                )
    if neg.get("angle-distance") and ap.get("collisions", {}).get("angle-distance"):
        c = ap["collisions"]["angle-distance"]
        L.append(
            f"- The paper's own count for the angle-distance approach (Algorithm 2's negative rewards, which "
            f"are *predicted* distances below 10 px): {mean_std_text(neg['angle-distance'], 0)} per run, "
            "against "
            f"{mean_std_text(c, 0)} ground-truth collisions "
            f"({neg['angle-distance']['mean'] / c['mean']:.2f}x). The "
            "cardinal approach's negative rewards are Algorithm 3's (objects predicted in "
            "Front), a different "
            f"quantity ({mean_std_text(neg.get('cardinal'), 0)}), so the approaches are compared on the "
            "ground truth."
        )
    if cps.get("angle-distance") and cps.get("random"):
        L.append(
            f"- Per agent-second (a waiting agent adds time but no distance): angle-distance "
            f"{ci_text(cps['angle-distance'])}, cardinal {ci_text(cps.get('cardinal'))}, random "
            f"{ci_text(cps['random'])}."
        )
    last = ap.get("last_minute") or {}
    if last:
        L += [
            "",
            "In the last simulated minute of each run (what the agents have learned by then):",
            "",
            "| condition | collisions per px, last minute | 95% CI |",
            "|---|---|---|",
        ]
        for n in names:
            L.append(f"| {n} | {mean_std_text(last.get(n), 3)} | {bounds_text(last.get(n), 3)} |")
    L.append("")
    diag = fig.get("diagnostics")
    if diag and diag.get("same_reward"):
        L += [
            "How much each look-ahead lets a learner tell its actions apart, measured on the scans of a "
            f"random fleet (the set-up above, seed {diag['seed']}, {diag['seconds']:g} s, "
            f"{diag['steps']} decision steps "
            "that see something; `fleet experiment` measures it with `lookahead_diagnostics`):",
            "",
            "| encoder | every action predicts the same state | every action predicts the same reward | "
            "mean spread of the predicted rewards |",
            "|---|---|---|---|",
        ]
        for n in ("angle-distance", "cardinal", "cardinal geometric"):
            L.append(
                f"| {n} | {diag['same_state'][n]:.1%} | {diag['same_reward'][n]:.1%} | "
                f"{diag['reward_spread'][n]:.2f} |"
            )
        geo = ap.get("cardinal geometric")
        if geo:
            L += [
                "",
                f"- Look-ahead: the paper's partition rotation gives {ci_text(ca)} collisions per "
                "px, the geometric "
                f"one {ci_text(geo)}. Under the geometric look-ahead every action predicts the same reward "
                "at "
                f"{diag['same_reward']['cardinal geometric']:.0%} of the steps, under the rotation at "
                f"{diag['same_reward']['cardinal']:.0%}: a 10 degree turn and a 1 px step "
                "seldom move an object "
                "across a 90 degree partition, while the rotation makes a turn look like a quarter turn.",
            ]
        L.append(
            f"- The angle-distance look-ahead predicts the same reward for every action at "
            f"{diag['same_reward']['angle-distance']:.0%} of the steps, and its predicted rewards spread "
            f"{diag['reward_spread']['angle-distance']:.2f} on average (Algorithm 2's reward is the "
            "distance itself, and one step moves it by at most the speed)."
        )
        L.append("")
    mem = ap.get("memory") or {}
    if mem:
        L += [
            "Memory of every process of a Zenoh fleet (peak RSS, MiB; the paper: under 30 MB for its whole "
            "simulator with its GUI):",
            "",
            "| approach | world | monitor | agent (max of 20) |",
            "|---|---|---|---|",
        ]
        for name, r in mem.items():
            L.append(f"| {name} | {r['world']} | {r['monitor']} | {r['agent_max']} |")
        L.append("")
        ok = all(r["agent_max"] is not None and r["agent_max"] <= 30 for r in mem.values())
        whole = ap.get("inproc_rss_mb")
        L += [
            "- "
            + (
                "Every learner process (one onboard computer) stays under 30 MiB, for both approaches, and "
                "the table size (500 or 16 states) makes no visible difference."
                if ok
                else "A learner process exceeds 30 MiB."
            ),
            "- **Not comparable** with the paper's figure: it measured its whole simulator with "
            "its GUI; an agent "
            "process is one onboard computer. The whole simulator in one process here (`--transport inproc`, "
            f"world, monitor and every learner, no GUI; measured in a fresh process) peaks at "
            f"{whole if whole is not None else 'n/a'} MiB; a Zenoh fleet is the sum of its "
            "processes (the table's "
            "world, monitor and each agent). (runs.csv's RSS columns are the experiment's worker processes' "
            "peaks, over every run each worker ran: not one run's.)",
            "",
        ]
    return L


def _sensitivity(fig: dict) -> list[str]:
    sens = fig["sensitivity"]
    L = [
        "## Sensitivity: which of our readings move the results",
        "",
        "The approaches experiment's set-up (20 agents, 200 obstacles, Wait enabled, "
        f"{_seconds(fig, 'sensitivity')}), each literal reading "
        "the code offers against our default, on the same seeds. *surface*: distances to the disc's edge "
        "(`--distance surface`; it also moves the collision threshold to 10 px from the edge, so the random "
        "policy is re-run under it); *ties turn-left*: Algorithm 1 scanning A' in the listed order (`--ties "
        "turn-left`); *respawn keep*: a leaver keeps its heading (`--respawn-heading keep`); and "
        "the set-up values "
        "the paper leaves unstated, each doubled: *speed x2* (2 px per tick), *radius x2* (10 px obstacles), "
        "*spacing x2* (border obstacles 40 px apart: gaps an agent fits through). *change* is the "
        "seed-by-seed change of collisions per px against the default; *vs random* the learners over the "
        "random policy under the same reading.",
        "",
        "| policy | reading | collisions per px | 95% CI | change | vs random | leaves "
        "| agent-caused share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in ("angle-distance", "cardinal", "random"):
        row = sens.get(name)
        if not row:
            continue
        L.append(
            f"| {name} | default | {mean_std_text(row['default'], 3)} | {bounds_text(row['default'], 3)} | | "
            f"{ratio_text(row.get('default ratio_to_random')) if name != 'random' else ''} | "
            f"{mean_std_text(row.get('default leaves'), 0)} | {_share(row.get('default agent_share'))} |"
        )
        for reading in MOVERS:
            if reading not in row:
                continue
            L.append(
                f"| {name} | {reading} | {mean_std_text(row[reading], 3)} | {bounds_text(row[reading], 3)} | "
                f"{change_text(row.get(f'{reading} change_pct'))} | "
                f"{ratio_text(row.get(f'{reading} ratio_to_random')) if name != 'random' else ''} | "
                f"{mean_std_text(row.get(f'{reading} leaves'), 0)} | "
                f"{_share(row.get(f'{reading} agent_share'))} |"
            )
    L += ["", SHARE_NOTE]
    L.append("")
    moved = []
    for name in ("angle-distance", "cardinal"):
        for reading in MOVERS:
            ch = (sens.get(name) or {}).get(f"{reading} change_pct")
            if ch and ch.get("mean") is not None and (ch["lo"] > 0 or ch["hi"] < 0):
                moved.append(f"{reading} for {name} ({change_text(ch)})")
    L += [
        "- Readings that move collisions per px beyond their interval: "
        + ("; ".join(moved) if moved else "none")
        + ". The others change it by less than the spread between seeds."
    ]
    roam = []
    for name in ("angle-distance", "cardinal", "random"):
        row = sens.get(name) or {}
        base = row.get("default leaves")
        for reading in MOVERS:
            st = row.get(f"{reading} leaves")
            if (
                base
                and st
                and st.get("mean") is not None
                and (st["hi"] < base["lo"] or st["lo"] > base["hi"])
            ):
                roam.append(f"{reading} for {name} ({ci_text(st, 0)} leaves against {ci_text(base, 0)})")
    if roam:
        L.append(
            "- Readings that also change how often agents leave the environment, beyond the intervals: "
            + "; ".join(roam)
            + ". Collisions per px alone do not show this; the leaves column does."
        )
    L.append("")
    return L


def write_report(out: Path, fig: dict, plots: list[str]) -> Path:
    meta = fig.get("meta", {})
    L = ["# Reproduction of the paper's experiments (section 4)", ""]
    L += [
        f"Generated by `fleet experiment` ({meta.get('repeats')} repeats per condition with seeds "
        f"1..{meta.get('repeats')}, the same for every condition; transport `{meta.get('transport')}`, "
        "lockstep clock; "
        f"durations {meta.get('durations')} simulated seconds{' (--quick)' if meta.get('quick') else ''}; "
        f"{meta.get('wall_seconds')} s of wall time with {meta.get('jobs')} jobs on {platform.machine()} "
        f"{platform.system()}, Python {platform.python_version()})."
        + (
            f" {meta['resumed']} of its {meta.get('runs')} runs were not run again: their results were kept "
            "from an earlier, interrupted run of the same configurations at the same version "
            "(`--resume`), so the wall "
            "time is the last part's."
            if meta.get("resumed")
            else ""
        )
        + (
            f" {meta['without_split']} runs carry no split of collisions by cause (kept from "
            "a version before "
            "the summary had it)."
            if meta.get("without_split")
            else ""
        ),
        "",
        "Figures are mean ± sample standard deviation over repeats, with the 95% confidence interval of "
        "the mean (Student t) in brackets. Defaults follow `docs/paper.md`: distances centre "
        "to centre, speed "
        "1 px/tick, obstacle radius 5 px, agent side 10 px, border spacing 20 px, r = 0.038, alpha = 1, "
        "gamma = 0.8. Nothing was tuned toward the paper's numbers, with one disclosure: the default "
        "distance was changed once, from the disc's surface to its centre, after the surface reading "
        "failed to beat the "
        "random policy (docs/paper.md says so; the sensitivity section measures both).",
        "",
    ]
    if "border" in fig:
        L += _border(fig, plots)
    if "area" in fig:
        L += area_section(fig, plots)
    if "approaches" in fig:
        L += _approaches(fig, plots)
        L += _learners(fig, plots)
    if "sensitivity" in fig:
        L += _sensitivity(fig)
        if "sensitivity_cpd.png" in plots:
            L += ["![sensitivity](sensitivity_cpd.png)", ""]
    if "learning_curves.png" in plots:
        L += [
            "## Learning curves",
            "",
            "Collisions per pixel travelled in each simulated minute (mean over repeats).",
            "",
            "![learning curves](learning_curves.png)",
            "",
        ]
    L += _why(fig)
    path = out / "report.md"
    path.write_text("\n".join(x for x in L if x is not None) + "\n")
    return path


def _why(fig: dict) -> list[str]:
    """Why our figures differ from the paper's: set-up facts, and what this run measured."""
    L = ["## Why figures differ", ""]
    sens = fig.get("sensitivity") or {}
    scaled = []
    for reading in SCALES:
        for name in ("angle-distance", "cardinal", "random"):
            row = sens.get(name) or {}
            ch, lv, base = (
                row.get(f"{reading} change_pct"),
                row.get(f"{reading} leaves"),
                row.get("default leaves"),
            )
            if ch and ch.get("mean") is not None and lv and base and base.get("mean"):
                scaled.append(
                    f"{reading} for {name}: collisions per px {change_text(ch)}, leaves "
                    f"{lv['mean'] / base['mean']:.2f}x"
                )
    L.append(
        "- **Unstated set-up.** The paper gives neither the agents' speed, nor the obstacles' size, nor the "
        "border's spacing. Ours are 1 px per tick, a 5 px radius and 20 px (docs/paper.md). "
        "Doubling each, on "
        "the approaches experiment's set-up and seeds (the sensitivity section): "
        + (
            "; ".join(scaled) + ". So the absolute counts depend on these unstated values, which is why we "
            "compare conditions, not counts, with the paper's."
            if scaled
            else "not measured in this run (hypothesis: the counts move with them)."
        )
    )
    ap = fig.get("approaches") or {}
    if ap.get("negative_rewards", {}).get("angle-distance") and ap.get("collisions", {}).get(
        "angle-distance"
    ):
        n, c = ap["negative_rewards"]["angle-distance"], ap["collisions"]["angle-distance"]
        L.append(
            "- **What counts as a collision.** The paper counts Algorithm 2's negative rewards (predicted "
            "distances below 10 px); the world counts decision steps actually taken within 10 px. Measured "
            f"side by side for the angle-distance learners: {n['mean']:.0f} against {c['mean']:.0f} per run "
            f"({n['mean'] / c['mean']:.2f}x). The cardinal approach never receives Algorithm 2's reward, so "
            "the approaches are compared on the world's count."
        )
    a = fig.get("area") or {}
    if a.get("negative_rewards_increase_pct"):
        ni = a["negative_rewards_increase_pct"]
        L.append(
            f"- **Area curve.** Our increases (+{a['increase_pct']['55']:.0f}%, "
            f"+{a['increase_pct']['23.4']:.0f}%) "
            f"are steeper than the paper's (+37%, +228%). Measured with the paper's own count the increases "
            f"are {signed_percent(ni.get('55'))} and {signed_percent(ni.get('23.4'))}; a random policy's are "
            f"{signed_percent(a['random_increase_pct'].get('55'))} and "
            f"{signed_percent(a['random_increase_pct'].get('23.4'))}, "
            "what the density of the same 250 obstacles and 25 agents does without any learning."
            + (wait_closer(a) if a.get("wait") else "")
        )
    if sens or ap:
        L.append(
            "- **What moves the results**, every mover these runs measure (collisions per px; a change is "
            "the mean of the seed-by-seed changes): " + _movers(sens, ap, a) + ""
        )
    L += [
        "- **Clock.** The paper ran its simulator at 125 ticks per second on the wall clock. We run in "
        "lockstep, deterministic, with the same simulated time; every agent acts every tick, as it would "
        "in real time with "
        "no missed deadlines.",
        "- **Repeats.** The paper averaged 10 runs for the border and area experiments and does not say how "
        "many for the approaches. We run the same number of repeats everywhere and report the spread.",
        "",
    ]
    return L
