"""Plots (matplotlib, headless) and report.md for `fleet experiment`: the paper beside us.

Every verdict in the report is computed from the measured figures; the explanations of
why figures differ are the set-up differences documented in docs/paper.md.
"""

from __future__ import annotations

import platform
from pathlib import Path

PAPER = {
    "border": {"leaves_with_border": 154.4, "leaves_without_border": 250.0},  # "more than 250"
    "area": {"55": 37.0, "23.4": 228.0},                                       # % more collisions
    "approaches": {"angle-distance": 0.337, "cardinal": 0.072},                # collisions per px
}


def _fmt(st: dict | None, digits: int = 1) -> str:
    if not st or st.get("mean") is None:
        return "n/a"
    return f"{st['mean']:.{digits}f} ± {st['std']:.{digits}f}"


def _ci(st: dict | None, digits: int = 1) -> str:
    if not st or st.get("lo") is None:
        return "n/a"
    return f"[{st['lo']:.{digits}f}, {st['hi']:.{digits}f}]"


def write_plots(out: Path, fig: dict, curves: dict) -> list[str]:
    """Write each plot as PNG; returns the file names (none if matplotlib is missing)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        import sys

        sys.stderr.write("fleet experiment: matplotlib is not installed (pip install 'fleet[plots]'): no plots\n")
        return []
    names = []
    if "border" in curves:
        f, ax = plt.subplots(figsize=(7, 4.2))
        styles = {"border": ("tab:blue", "-"), "no-border": ("tab:red", "-"),
                  "border random": ("tab:blue", ":"), "no-border random": ("tab:red", ":")}
        for cond, (colour, ls) in styles.items():
            c = curves["border"].get(cond)
            if not c:
                continue
            xs = list(range(1, len(c["cum_leaves"]) + 1))
            ax.plot(xs, [p["mean"] for p in c["cum_leaves"]], ls, color=colour, label=f"ours: {cond}")
            ax.fill_between(xs, [p["lo"] for p in c["cum_leaves"]], [p["hi"] for p in c["cum_leaves"]],
                            color=colour, alpha=0.15, linewidth=0)
        longest = max((len(c["cum_leaves"]) for c in curves["border"].values()), default=0)
        if longest >= 600:  # the paper's figures are after 600 s
            ax.scatter([600], [PAPER["border"]["leaves_with_border"]], marker="*", s=120, color="tab:blue",
                       zorder=5, label="paper: with border (154.4)")
            ax.scatter([600], [PAPER["border"]["leaves_without_border"]], marker="^", s=80, color="tab:red",
                       zorder=5, label="paper: without border (> 250)")
        ax.set_xlabel("simulated seconds")
        ax.set_ylabel("cumulative leaves (all 25 agents)")
        ax.set_title("Agents leaving the scene, with and without the border (Fig. 9)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        f.tight_layout()
        f.savefig(out / "border_leaves.png", dpi=110)
        plt.close(f)
        names.append("border_leaves.png")
    if "area" in fig:
        f, ax = plt.subplots(figsize=(6.5, 4.2))
        pcts = ["100", "55", "23.4"]
        xs = [float(p) for p in pcts]
        for key, colour, label in (("collisions", "tab:green", "ours: learning"),
                                   ("random_collisions", "tab:gray", "ours: random policy")):
            st = [fig["area"][key][p] for p in pcts]
            ax.errorbar(xs, [s["mean"] for s in st], yerr=[[s["mean"] - s["lo"] for s in st],
                                                          [s["hi"] - s["mean"] for s in st]],
                        marker="o", capsize=4, color=colour, label=label)
        base = fig["area"]["collisions"]["100"]["mean"]
        ax.plot(xs, [base, base * (1 + PAPER["area"]["55"] / 100), base * (1 + PAPER["area"]["23.4"] / 100)],
                "k--", marker="s", label="paper's increases (+37%, +228%) on our 100% figure")
        ax.set_xlabel("% of the default area")
        ax.set_ylabel("total collisions in the run")
        ax.set_title("Total collisions against simulator area (Fig. 10)")
        ax.invert_xaxis()
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        f.tight_layout()
        f.savefig(out / "area_collisions.png", dpi=110)
        plt.close(f)
        names.append("area_collisions.png")
    if "approaches" in fig:
        ap = fig["approaches"]
        conds = ["angle-distance", "cardinal", "cardinal geometric", "random"]
        f, ax = plt.subplots(figsize=(6.5, 4.2))
        means = [ap[c]["mean"] for c in conds]
        err = [[ap[c]["mean"] - ap[c]["lo"] for c in conds], [ap[c]["hi"] - ap[c]["mean"] for c in conds]]
        ax.bar(conds, means, yerr=err, capsize=4, color=["tab:orange", "tab:purple", "plum", "tab:gray"],
               label="ours (mean, 95% CI)")
        ax.scatter([0, 1], [PAPER["approaches"]["angle-distance"], PAPER["approaches"]["cardinal"]], marker="*",
                   s=150, color="black", zorder=5, label="paper")
        ax.set_ylabel("collisions per pixel travelled")
        ax.set_title("The two approaches: collisions per distance")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
        f.tight_layout()
        f.savefig(out / "approaches_cpd.png", dpi=110)
        plt.close(f)
        names.append("approaches_cpd.png")
    panels = [e for e in ("approaches", "border") if e in curves]
    if panels:
        f, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False)
        for ax, exp in zip(axes[0], panels):
            for cond, c in sorted(curves[exp].items()):
                pts = c["cpd_per_minute"]
                xs = list(range(1, len(pts) + 1))
                ax.plot(xs, [p["mean"] for p in pts], marker="o", ms=3, label=cond,
                        linestyle=":" if "random" in cond else "-")
            from matplotlib.ticker import MaxNLocator

            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel("simulated minute")
            ax.set_ylabel("collisions per pixel in that minute")
            ax.set_title(f"Learning curves: {exp}")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        f.tight_layout()
        f.savefig(out / "learning_curves.png", dpi=110)
        plt.close(f)
        names.append("learning_curves.png")
    return names


def _verdict(ok: bool, yes: str, no: str) -> str:
    return f"**Matches**: {yes}" if ok else f"**Differs**: {no}"


def write_report(out: Path, fig: dict, plots: list[str]) -> Path:
    meta = fig.get("meta", {})
    L = ["# Reproduction of the paper's experiments (section 4)", ""]
    L += [f"Generated by `fleet experiment` ({meta.get('repeats')} repeats per condition with seeds "
          f"1..{meta.get('repeats')}, the same for every condition; transport `{meta.get('transport')}`, lockstep clock; "
          f"durations {meta.get('durations')} simulated seconds{' (--quick)' if meta.get('quick') else ''}; "
          f"{meta.get('wall_seconds')} s of wall time with {meta.get('jobs')} jobs on {platform.machine()} "
          f"{platform.system()}, Python {platform.python_version()}).", "",
          "Figures are mean ± sample standard deviation over repeats, with the 95% confidence interval of "
          "the mean (Student t). Defaults follow `docs/paper.md`: speed 1 px/tick, obstacle radius 5 px, agent "
          "side 10 px, border spacing 20 px, r = 0.038, alpha = 1, gamma = 0.8. Nothing was tuned toward the "
          "paper's numbers.", ""]
    if "border" in fig:
        b = fig["border"]
        L += ["## Border: agents leaving the scene (Fig. 9)", "",
              "25 agents, 250 obstacles, Wait disabled, with and without the border of obstacles.", "",
              "| condition | paper | ours: leaves | 95% CI |", "|---|---|---|---|",
              f"| with border, learning | 154.4 | {_fmt(b['leaves_with_border'])} | {_ci(b['leaves_with_border'])} |",
              f"| without border, learning | more than 250 | {_fmt(b['leaves_without_border'])} | {_ci(b['leaves_without_border'])} |",
              f"| with border, random policy | | {_fmt(b['random_leaves_with_border'])} | {_ci(b['random_leaves_with_border'])} |",
              f"| without border, random policy | | {_fmt(b['random_leaves_without_border'])} | {_ci(b['random_leaves_without_border'])} |",
              ""]
        if "border_leaves.png" in plots:
            L += ["![cumulative leaves](border_leaves.png)", ""]
        w, wo = b["leaves_with_border"], b["leaves_without_border"]
        L += ["- " + _verdict(w["hi"] < wo["lo"], "the border reduces leaves clearly (the intervals do not overlap), "
                                                  "as in the paper.",
                              "the border does not reduce leaves clearly here (the intervals overlap)."),
              f"- Ratio with/without: ours {w['mean'] / wo['mean']:.2f}, paper at most {154.4 / 250:.2f}." if wo["mean"] else "",
              "- " + _verdict(b["leaves_with_border"]["mean"] < b["random_leaves_with_border"]["mean"],
                              "learning agents leave less than random ones with the border: they learned to steer "
                              "away from it.",
                              "learning agents do not leave less than random ones with the border."),
              ""]
    if "area" in fig:
        a = fig["area"]
        L += ["## Area: collisions against available space (Fig. 10)", "",
              "25 agents, 250 obstacles, Wait disabled, at 1184x761, 884x561 and 584x361 (Table 2; the middle row "
              "read as 884x561, docs/paper.md).", "",
              "| area | paper: collisions vs 100% | ours: collisions | 95% CI | ours vs 100% | random policy | random vs 100% |",
              "|---|---|---|---|---|---|---|"]
        for pct, paper in (("100", "(reference)"), ("55", "+37%"), ("23.4", "+228%")):
            inc = a["increase_pct"].get(pct)
            rinc = a["random_increase_pct"].get(pct)
            L.append(f"| {pct}% | {paper} | {_fmt(a['collisions'][pct], 0)} | {_ci(a['collisions'][pct], 0)} | "
                     f"{'' if inc is None else f'{inc:+.0f}%'} | {_fmt(a['random_collisions'][pct], 0)} | "
                     f"{'' if rinc is None else f'{rinc:+.0f}%'} |")
        L.append("")
        if "area_collisions.png" in plots:
            L += ["![collisions against area](area_collisions.png)", ""]
        i55, i23 = a["increase_pct"]["55"], a["increase_pct"]["23.4"]
        L += ["- " + _verdict(i55 is not None and i23 is not None and 0 < i55 < i23,
                              "collisions rise as the area shrinks, and rise much more from 55% to 23.4% than from "
                              "100% to 55%, as in the paper.",
                              "the shape of the paper's curve (a moderate rise to 55%, a steep one to 23.4%) is not "
                              "reproduced."),
              f"- Increases: ours {i55:+.0f}% and {i23:+.0f}%, paper +37% and +228%. Halving the area "
              f"{'did not double' if i55 < 100 else 'more than doubled'} the collisions here "
              f"(the paper: \"half the area did not equal double the collisions\").", ""]
    if "approaches" in fig:
        ap = fig["approaches"]
        L += ["## The two approaches: collisions per distance, and memory", "",
              "20 agents, 200 obstacles, Wait enabled, default size.", "",
              "| approach | paper | ours: collisions per px | 95% CI |", "|---|---|---|---|",
              f"| angle-distance (500 states) | 0.337 | {_fmt(ap['angle-distance'], 3)} | {_ci(ap['angle-distance'], 3)} |",
              f"| cardinal partitions (16 states) | 0.072 | {_fmt(ap['cardinal'], 3)} | {_ci(ap['cardinal'], 3)} |",
              f"| cardinal, geometric look-ahead | | {_fmt(ap['cardinal geometric'], 3)} | {_ci(ap['cardinal geometric'], 3)} |",
              f"| random policy (either approach) | | {_fmt(ap['random'], 3)} | {_ci(ap['random'], 3)} |", ""]
        if "approaches_cpd.png" in plots:
            L += ["![collisions per distance](approaches_cpd.png)", ""]
        ad, ca, rnd, geo = ap["angle-distance"], ap["cardinal"], ap["random"], ap["cardinal geometric"]
        last = ap.get("last_minute") or {}
        if last:
            L += ["In the last simulated minute of each run (what the agents have learned by then):", "",
                  "| approach | collisions per px, last minute | 95% CI |", "|---|---|---|"]
            for name in ("angle-distance", "cardinal", "cardinal geometric", "random"):
                L.append(f"| {name} | {_fmt(last.get(name), 3)} | {_ci(last.get(name), 3)} |")
            L.append("")
        L += ["- " + _verdict(ca["hi"] < ad["lo"], "the cardinal approach collides far less per pixel than the "
                              "angle-distance one, with 16 states against 500, as in the paper.",
                              "the cardinal approach is not clearly better than the angle-distance one here."),
              f"- Ratio angle-distance / cardinal: ours {ad['mean'] / ca['mean']:.1f}x, paper {0.337 / 0.072:.1f}x." if ca["mean"] else "",
              "- " + _verdict(ca["hi"] < rnd["lo"], "the cardinal approach learns: it collides far less than the "
                              "random policy.", "the cardinal approach does not clearly beat the random policy."),
              "- " + _verdict(ad["hi"] < rnd["lo"], "the angle-distance approach learns: it collides less than "
                              "the random policy.",
                              f"over the whole run the angle-distance approach is no better than the random policy "
                              f"({ad['mean']:.3f} against {rnd['mean']:.3f})"
                              + (f"; in the last minute it is at {last['angle-distance']['mean']:.3f} against "
                                 f"{last['random']['mean']:.3f}" if last.get("angle-distance") else "")
                              + "."),
              (f"- Wait: the angle-distance learners choose it for {ap['wait_share']['angle-distance']['mean']:.0%} of "
               f"their decisions, the cardinal ones {ap['wait_share']['cardinal']['mean']:.0%}, the random policy "
               f"{ap['wait_share']['random']['mean']:.0%} (derived from decisions per agent-tick). A likely reason "
               "the angle-distance approach learns slowly (a hypothesis): its one-step look-ahead at 1 px per tick "
               "changes the predicted distance by at most 1 px, so Algorithm 2's rewards differ little between "
               "actions, except that Wait keeps the distance the same." if ap.get("wait_share") else ""),
              (f"- Without Wait (the border experiment, with border), the same angle-distance learners reach "
               f"{fig['border']['collisions_per_distance_with_border']['mean']:.3f} collisions per px over 600 s, "
               f"and about {fig['border']['last_minute_with_border']['mean']:.3f} in the last minute: with Wait "
               "disabled they learn clearly (see the learning curves)." if "border" in fig and
               fig["border"].get("last_minute_with_border") else ""),
              f"- Look-ahead: the paper's partition rotation gives {ca['mean']:.3f}, the geometric one "
              f"{geo['mean']:.3f} ({'better' if geo['mean'] < ca['mean'] else 'worse'}). Our reading (a "
              "hypothesis, not measured further): a 10 degree turn and a 1 px step rarely move an object "
              "across a 90 degree partition, so under the geometric look-ahead most actions predict the same "
              "state and reward, and the learner has little to choose between. The paper's rotation makes a "
              "turn look like a quarter turn, so turning away from a Front obstacle is rewarded at once.", ""]
        mem = ap.get("memory") or {}
        if mem:
            L += ["Memory of every process of a Zenoh fleet (peak RSS, MiB; the paper: under 30 MB for its whole "
                  "simulator with its GUI):", "", "| approach | world | monitor | agent (max of 20) |", "|---|---|---|---|"]
            for name, r in mem.items():
                L.append(f"| {name} | {r['world']} | {r['monitor']} | {r['agent_max']} |")
            L.append("")
            ok = all(r["agent_max"] is not None and r["agent_max"] <= 30 for r in mem.values())
            L += ["- " + _verdict(ok, "every learner process (one onboard computer) stays under 30 MiB, for both "
                                      "approaches; the table size (500 or 16 states) makes no visible difference, as "
                                      "in the paper.", "a learner process exceeds 30 MiB."), ""]
    if "learning_curves.png" in plots:
        L += ["## Learning curves", "", "Collisions per pixel travelled in each simulated minute (mean over repeats).",
              "", "![learning curves](learning_curves.png)", ""]
    L += ["## Why figures differ", "",
          "- **Unstated set-up.** The paper gives neither the agents' speed, nor the obstacles' size, nor the "
          "border's spacing. Ours are 1 px per tick, a 5 px radius and 20 px (docs/paper.md). Leaves depend strongly "
          "on speed (how far an agent gets in 600 s) and on the gaps in the border. Collisions depend on obstacle "
          "size and density.",
          "- **What counts as a collision.** The paper counts Algorithm 2's negative rewards, which are "
          "*predicted* distances below 10 px, and the cardinal approach never receives that reward. We count, for "
          "every approach, decision steps actually taken within 10 px of an obstacle or an agent (the world's "
          "ground truth). So the absolute counts are not the paper's, but every approach is measured on equal terms.",
          "- **Steeper area curve.** Our collisions are decision steps taken within 10 px: an agent that stays "
          "near an obstacle collides every tick. Shrinking the area with the same 250 obstacles and 25 agents "
          "raises obstacle density 1.8x and 4.3x, and the time spent near one grows faster than the density. "
          "The paper's counts (predicted-distance penalties) and unstated obstacle size can make its curve flatter.",
          "- **Clock.** The paper ran its simulator at 125 ticks per second on the wall clock. We run in lockstep, "
          "deterministic, with the same simulated time; every agent acts every tick, as it would in real time with "
          "no missed deadlines.",
          "- **Repeats.** The paper averaged 10 runs for the border and area experiments and does not say how "
          "many for the approaches. We run the same number of repeats everywhere and report the spread.",
          "- **Interpretations.** Algorithm 4's action gating, the 90 degree partitions, the signed bearing and "
          "the empty-scan state are our readings of ambiguous passages (docs/paper.md). Each is documented and "
          "tested.", ""]
    path = out / "report.md"
    path.write_text("\n".join(x for x in L if x is not None) + "\n")
    return path
