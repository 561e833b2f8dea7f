"""report.md's area section (Fig. 10): the paper's rows beside ours, with Wait and under the
literal ties, and the collision steps' causes at each area."""

from __future__ import annotations

from fleet.lab.fmt import signed_percent, verdict
from fleet.monitor.stats import bounds_text, ci_text, mean_std_text, ratio_text

__all__ = ["area_section", "wait_closer"]


def area_section(fig: dict, plots: list[str]) -> list[str]:
    """report.md's area section, its lines: the paper's Fig. 10 rows beside ours, the verdicts,
    with Wait and under the literal ties, and the collision steps' causes at each area."""
    a = fig["area"]
    L = [
        "## Area: collisions against available space (Fig. 10)",
        "",
        "The angle-distance learners (as the border experiment's), 25 agents, 250 obstacles, Wait disabled, "
        "at 1184x761, 884x561 and 584x361 (Table 2; the middle row read as 884x561, docs/paper.md). Two "
        "counts: the world's ground truth (decision steps taken with the nearest centre closer than 10 px) "
        "and the paper's own, Algorithm 2's negative rewards (section 5: \"a "
        'collision was counted every time an agent received a negative reward").',
        "",
        "| area | paper: collisions vs 100% | ours: collisions | 95% CI | vs 100% "
        "| paper's count (negative rewards) | vs 100% | random policy | vs 100% |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    neg = a.get("negative_rewards") or {}
    for pct, paper in (("100", "(reference)"), ("55", "+37%"), ("23.4", "+228%")):
        inc = a["increase_pct"].get(pct)
        ninc = (a.get("negative_rewards_increase_pct") or {}).get(pct)
        rinc = a["random_increase_pct"].get(pct)
        L.append(
            f"| {pct}% | {paper} | {mean_std_text(a['collisions'][pct], 0)} | "
            f"{bounds_text(a['collisions'][pct], 0)} | "
            f"{'' if inc is None else f'{inc:+.0f}%'} | {mean_std_text(neg.get(pct), 0)} | "
            f"{'' if ninc is None else f'{ninc:+.0f}%'} | {mean_std_text(a['random_collisions'][pct], 0)} | "
            f"{'' if rinc is None else f'{rinc:+.0f}%'} |"
        )
    L.append("")
    if "area_collisions.png" in plots:
        L += ["![collisions against area](area_collisions.png)", ""]
    ratio = a.get("increase_ratio") or {}
    r55, r23 = ratio.get("55/100"), ratio.get("23.4/55")
    i55, i23 = a["increase_pct"]["55"], a["increase_pct"]["23.4"]
    if r55 and r23 and r55.get("mean") is not None:
        L += [
            "- "
            + verdict(
                r55["lo"] > 1 and r23["lo"] > 1,
                f"collisions rise as the area shrinks: per seed, 55% of the area gives {ratio_text(r55)} the "
                f"collisions of 100%, and 23.4% gives {ratio_text(r23)} those of 55%.",
                f"collisions do not clearly rise at every step: {ratio_text(r55)} from 100% to 55%, "
                f"{ratio_text(r23)} from 55% to 23.4%.",
            ),
            "- "
            + verdict(
                r23["lo"] > r55["hi"],
                f"they rise faster below 55%: the step from 55% to 23.4% multiplies them by "
                f"{r23['mean']:.2f}, the step from 100% to 55% by {r55['mean']:.2f} (the intervals "
                "do not overlap), as the paper's steep rise to 23.4% says.",
                f"they do not clearly rise faster below 55% ({ratio_text(r23)} against {ratio_text(r55)}).",
            ),
        ]
    L += [
        f"- Increases over 100%: ours +{i55:.0f}% and +{i23:.0f}%; the paper's own count here "
        f"{signed_percent((a.get('negative_rewards_increase_pct') or {}).get('55'))} and "
        f"{signed_percent((a.get('negative_rewards_increase_pct') or {}).get('23.4'))}; the paper +37% and "
        "+228%; "
        f"a random policy {signed_percent(a['random_increase_pct'].get('55'))} and "
        f"{signed_percent(a['random_increase_pct'].get('23.4'))} (the density of obstacles alone). The "
        "paper's "
        "+228% reads as over 100%; read as over 55%, it would be "
        f"{signed_percent((1 + 2.28) * (1 + 0.37) * 100 - 100)} over 100%.",
        "- " + _density_reading(i55, i23),
        "",
    ]
    L += _area_wait(a)
    return L


def _area_wait(a: dict) -> list[str]:
    """The area experiment with Wait and under the literal ties, and the collision steps' causes."""
    L = []
    w = a.get("wait")
    share = a.get("agent_share") or {}
    if w:
        L += [
            "### With Wait, and under the literal ties",
            "",
            "The same worlds with Wait enabled (as the approaches experiment runs; the paper's section 5 "
            'says the agents "could only turn left or right or keep going straight", so the rows above run '
            "without it), and under the literal ties (Algorithm 1 scanning A' in the listed order, TurnLeft "
            "first), both ways.",
            "",
            "| area | paper vs 100% | Wait off | vs 100% | Wait on | vs 100% | ties, Wait off | vs 100% | "
            "ties, Wait on | vs 100% | random, Wait on | vs 100% |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        ties = a.get("ties") or {}
        for pct, paper in (("100", "(reference)"), ("55", "+37%"), ("23.4", "+228%")):
            cells = [f"{pct}%", paper]
            for st, inc in (
                (a["collisions"], a["increase_pct"]),
                (w["collisions"], w["increase_pct"]),
                ((ties.get("ties") or {}).get("collisions"), (ties.get("ties") or {}).get("increase_pct")),
                (
                    (ties.get("wait ties") or {}).get("collisions"),
                    (ties.get("wait ties") or {}).get("increase_pct"),
                ),
                (w["random_collisions"], w["random_increase_pct"]),
            ):
                cells.append(mean_std_text((st or {}).get(pct), 0))
                v = (inc or {}).get(pct)
                cells.append("" if v is None else f"{v:+.0f}%")
            L.append("| " + " | ".join(cells) + " |")
        L.append("")
        wi, oi = w["increase_pct"], a["increase_pct"]
        if wi.get("55") is not None and wi.get("23.4") is not None:
            moves = {"Wait": wi["23.4"] - oi["23.4"]}
            ti = ((ties.get("ties") or {}).get("increase_pct") or {}).get("23.4")
            if ti is not None:
                moves["the literal ties"] = ti - oi["23.4"]
            top = max(moves, key=lambda k: abs(moves[k]))
            L.append(
                f"- With Wait the learners' increases are {signed_percent(wi['55'])} and "
                f"{signed_percent(wi['23.4'])} (the "
                f"paper's +37% and +228%; without Wait {signed_percent(oi['55'])} and "
                f"{signed_percent(oi['23.4'])}). Of the "
                "two settings varied here, the one that moves the increase at 23.4% most is "
                + top
                + " ("
                + ", ".join(f"{k} {v:+.0f} points" for k, v in moves.items())
                + "). Read against 55%, the "
                "paper's +228% would be +349% over 100%."
            )
            L.append("")
    if share:
        L += [
            "### What the collision steps are",
            "",
            "A collision step is *obstacle-caused* when a static obstacle (random or border) is closer than "
            "the collision distance, *agent-caused* when only other agents are: the share below is "
            "the agent-caused "
            "one (mean and 95% interval over seeds), the ceiling of what coordination between agents could "
            "remove (docs/results/congestion aims at it).",
            "",
            "| area | learners, Wait off | random, Wait off | learners, Wait on | random, Wait on |",
            "|---|---|---|---|---|",
        ]
        for pct in ("100", "55", "23.4"):
            L.append(
                f"| {pct}% | "
                + " | ".join(
                    ci_text(share.get(f"{pct}{s}"), 3) for s in ("", " random", " wait", " wait random")
                )
                + " |"
            )
        L.append("")
    return L


def wait_closer(a: dict) -> str:
    """Whether Wait brings the area curve closer to the paper's, computed."""
    wi, oi = a["wait"]["increase_pct"], a["increase_pct"]
    if None in (wi.get("55"), wi.get("23.4"), oi.get("55"), oi.get("23.4")):
        return ""
    gap_on = abs(wi["55"] - 37) + abs(wi["23.4"] - 228)
    gap_off = abs(oi["55"] - 37) + abs(oi["23.4"] - 228)
    return (
        " With Wait enabled (which the paper's section 5 leaves out of this experiment) the learners' "
        f"increases are {signed_percent(wi['55'])} and {signed_percent(wi['23.4'])}, "
        f"{'closer to' if gap_on < gap_off else 'farther from'} the paper's (summed distance to +37% and "
        f"+228%: {gap_on:.0f} points with Wait, {gap_off:.0f} without)."
    )


def _density_reading(i55: float, i23: float) -> str:
    """The area experiment against density: 55% of the area is 1.82x the density, 23.4% 4.27x."""
    x55, x23 = 1 + i55 / 100, 1 + i23 / 100
    d55, d23 = 100 / 55, 100 / 23.4
    m55, m23 = ("more than" if x > d else "less than" for x, d in ((x55, d55), (x23, d23)))
    return (
        f"Against density: 55% of the area is {d55:.2f}x the density of agents and obstacles, and collisions "
        f"rose {x55:.2f}x, {m55} in proportion; 23.4% is {d23:.2f}x, and they rose {x23:.2f}x, "
        f'{m23} in proportion. The paper\'s "half the area did not equal double the collisions" '
        f"says less than in proportion: {'so do' if x55 < d55 else 'not'} these runs."
    )
