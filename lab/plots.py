"""The plots of `fleet experiment` (matplotlib, headless): each experiment's measured curves and
bars beside the paper's figures (``PAPER``)."""

from __future__ import annotations

import sys
from pathlib import Path

from fleet.lab.conditions import MOVERS

__all__ = ["other_learner", "PAPER", "pyplot", "write_plots"]

PAPER = {
    "border": {"leaves_with_border": 154.4, "leaves_without_border": 250.0},  # "more than 250"
    "area": {"55": 37.0, "23.4": 228.0},  # % more collisions
    "approaches": {"angle-distance": 0.337, "cardinal": 0.072},  # collisions per px
}


def pyplot(who: str | None = None):
    """matplotlib's pyplot, headless (Agg), or None when the plots extra is not installed (then
    ``who``, if given, says so on stderr: there are no plots)."""
    try:
        import matplotlib  # lazy: an optional extra

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # lazy: an optional extra
    except ImportError:
        if who:
            sys.stderr.write(f"{who}: matplotlib is not installed (pip install 'fleet[plots]'): no plots\n")
        return None
    return plt


def other_learner(condition: str) -> bool:
    """A condition of the approaches experiment run with a learner other than SARSA."""
    return condition.rsplit(" ", 1)[-1] in ("q-learning", "expected-sarsa")


def _finish(plt, f, ax, path: Path, names: list[str]) -> None:
    """Legend, grid, layout; write the figure and name it."""
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)
    names.append(path.name)


def _save_bars(plt, f, ax, groups: list[str], title: str, path: Path) -> None:
    """Finish a grouped bar chart of collisions per px and write it."""
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylabel("collisions per pixel travelled")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)


def write_plots(out: Path, fig: dict, curves: dict) -> list[str]:
    """Write each plot as PNG; returns the file names (none if matplotlib is missing)."""
    plt = pyplot("fleet experiment")
    if plt is None:
        return []
    names = []
    if "border" in curves:
        f, ax = plt.subplots(figsize=(7, 4.2))
        styles = {
            "border": ("tab:blue", "-"),
            "no-border": ("tab:red", "-"),
            "border random": ("tab:blue", ":"),
            "no-border random": ("tab:red", ":"),
        }
        for cond, (colour, ls) in styles.items():
            c = curves["border"].get(cond)
            if not c:
                continue
            xs = list(range(1, len(c["cum_leaves"]) + 1))
            ax.plot(xs, [p["mean"] for p in c["cum_leaves"]], ls, color=colour, label=f"ours: {cond}")
            ax.fill_between(
                xs,
                [p["lo"] for p in c["cum_leaves"]],
                [p["hi"] for p in c["cum_leaves"]],
                color=colour,
                alpha=0.15,
                linewidth=0,
            )
        longest = max((len(c["cum_leaves"]) for c in curves["border"].values()), default=0)
        if longest >= 600:  # the paper's figures are after 600 s
            ax.scatter(
                [600],
                [PAPER["border"]["leaves_with_border"]],
                marker="*",
                s=120,
                color="tab:blue",
                zorder=5,
                label="paper: with border (154.4)",
            )
            ax.scatter(
                [600],
                [PAPER["border"]["leaves_without_border"]],
                marker="^",
                s=80,
                color="tab:red",
                zorder=5,
                label="paper: without border (> 250)",
            )
        ax.set_xlabel("simulated seconds")
        ax.set_ylabel("cumulative leaves (all 25 agents)")
        ax.set_title("Agents leaving the scene, with and without the border (Fig. 9)")
        _finish(plt, f, ax, out / "border_leaves.png", names)
    if "area" in fig:
        f, ax = plt.subplots(figsize=(6.5, 4.2))
        pcts = ["100", "55", "23.4"]
        xs = [float(p) for p in pcts]
        for key, colour, label in (
            ("collisions", "tab:green", "ours: learning"),
            ("random_collisions", "tab:gray", "ours: random policy"),
        ):
            st = [fig["area"][key][p] for p in pcts]
            ax.errorbar(
                xs,
                [s["mean"] for s in st],
                yerr=[[s["mean"] - s["lo"] for s in st], [s["hi"] - s["mean"] for s in st]],
                marker="o",
                capsize=4,
                color=colour,
                label=label,
            )
        base = fig["area"]["collisions"]["100"]["mean"]
        ax.plot(
            xs,
            [base, base * (1 + PAPER["area"]["55"] / 100), base * (1 + PAPER["area"]["23.4"] / 100)],
            "k--",
            marker="s",
            label="paper's increases (+37%, +228%) on our 100% figure",
        )
        ax.set_xlabel("% of the default area")
        ax.set_ylabel("total collisions in the run")
        ax.set_title("Total collisions against simulator area (Fig. 10)")
        ax.invert_xaxis()
        _finish(plt, f, ax, out / "area_collisions.png", names)
    if "approaches" in fig:
        ap = fig["approaches"]
        conds = [
            c
            for c in ap.get("order", ["angle-distance", "cardinal", "cardinal geometric", "random"])
            if c in ap and not other_learner(c)
        ]
        f, ax = plt.subplots(figsize=(8, 4.6))
        means = [ap[c]["mean"] for c in conds]
        err = [[ap[c]["mean"] - ap[c]["lo"] for c in conds], [ap[c]["hi"] - ap[c]["mean"] for c in conds]]
        palette = {"angle-distance": "tab:orange", "cardinal": "tab:purple", "random": "tab:gray"}
        colours = [palette.get(c.split(" ")[0], "plum") if "geometric" not in c else "plum" for c in conds]
        ax.bar(range(len(conds)), means, yerr=err, capsize=4, color=colours, label="ours (mean, 95% CI)")
        ax.set_xticks(range(len(conds)), [c.replace(" ", "\n") for c in conds], fontsize=8)
        ax.scatter(
            [conds.index("angle-distance"), conds.index("cardinal")],
            [PAPER["approaches"]["angle-distance"], PAPER["approaches"]["cardinal"]],
            marker="*",
            s=150,
            color="black",
            zorder=5,
            label="paper",
        )
        ax.set_ylabel("collisions per pixel travelled")
        ax.set_title("The two approaches: collisions per distance (Wait enabled)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
        f.tight_layout()
        f.savefig(out / "approaches_cpd.png", dpi=110)
        plt.close(f)
        names.append("approaches_cpd.png")
        learners = [
            lr
            for lr in ("q-learning", "expected-sarsa")
            if f"angle-distance {lr}" in ap or f"cardinal {lr}" in ap
        ]
        if learners:
            f, ax = plt.subplots(figsize=(7, 4.2))
            approaches = ("angle-distance", "cardinal")
            width = 0.8 / (1 + len(learners))
            for i, lr in enumerate(("sarsa", *learners)):
                cs = [a if lr == "sarsa" else f"{a} {lr}" for a in approaches]
                st = [ap.get(c) or {} for c in cs]
                xs = [k + (i - len(learners) / 2) * width for k in range(len(approaches))]
                m = [x.get("mean") or 0.0 for x in st]
                e = [
                    [(x.get("mean") or 0.0) - (x.get("lo") or 0.0) for x in st],
                    [(x.get("hi") or 0.0) - (x.get("mean") or 0.0) for x in st],
                ]
                ax.bar(xs, m, width=width, yerr=e, capsize=3, label=lr)
            if ap.get("random", {}).get("mean") is not None:
                ax.axhline(ap["random"]["mean"], color="tab:gray", ls=":", label="random policy")
            _save_bars(
                plt,
                f,
                ax,
                approaches,
                "Three tabular learners on the same worlds (mean, 95% CI)",
                out / "learners_cpd.png",
            )
            names.append("learners_cpd.png")
    if "sensitivity" in fig:
        sens = fig["sensitivity"]
        readings = ["default", *MOVERS]
        policies = [p for p in ("angle-distance", "cardinal", "random") if p in sens]
        f, ax = plt.subplots(figsize=(10, 4.5))
        width = 0.8 / len(readings)
        for j, reading in enumerate(readings):
            xs, ys, lo, hi = [], [], [], []
            for i, pol in enumerate(policies):
                st = sens[pol].get(reading)
                if st and st.get("mean") is not None:
                    xs.append(i + (j - (len(readings) - 1) / 2) * width)
                    ys.append(st["mean"])
                    lo.append(st["mean"] - st["lo"])
                    hi.append(st["hi"] - st["mean"])
            ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=reading)
        _save_bars(
            plt,
            f,
            ax,
            policies,
            "Sensitivity to our readings of the paper and to the unstated set-up (mean, 95% CI)",
            out / "sensitivity_cpd.png",
        )
        names.append("sensitivity_cpd.png")
    panels = [e for e in ("approaches", "border") if e in curves]
    if panels:
        f, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False)
        for ax, exp in zip(axes[0], panels):
            for cond, c in sorted(curves[exp].items()):
                pts = c["cpd_per_minute"]
                xs = list(range(1, len(pts) + 1))
                ax.plot(
                    xs,
                    [p["mean"] for p in pts],
                    marker="o",
                    ms=3,
                    label=cond,
                    linestyle=":" if "random" in cond else "-",
                )
            from matplotlib.ticker import MaxNLocator  # lazy: an optional extra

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
