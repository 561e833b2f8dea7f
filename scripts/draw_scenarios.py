"""Draw the shipped scenarios (walls as their obstacle discs, stations, the depot, the lanes)
into docs/scenarios.png: python scripts/draw_scenarios.py (needs the plots extra)."""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from fleet.baggage.lanes import Lanes  # noqa: E402
from fleet.wire.scenario import SHIPPED, load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def draw(ax, name: str) -> None:
    sc = load_scenario(name)
    lanes = Lanes(sc)
    for a, nbrs in lanes.adj.items():
        (ax0, ay0) = lanes.nodes[a]
        for b, _ in nbrs:
            if a < b:
                bx, by = lanes.nodes[b]
                ax.plot([ax0, bx], [ay0, by], color="#c8d6e5", lw=0.6 if lanes.grid else 1.5, zorder=1)
    pts = sc.wall_points()
    if pts:
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=4, color="#444", zorder=2)
    for s in sc.stations:
        colour = "#2e86de" if s.role == "pickup" else "#ee5253"
        ax.add_patch(plt.Circle((s.x, s.y), s.radius, color=colour, zorder=3))
    x, y, r = sc.depot
    ax.add_patch(plt.Circle((x, y), r, fill=False, color="#10ac84", lw=2, zorder=3))
    ax.set_xlim(0, sc.width)
    ax.set_ylim(sc.height, 0)  # screen coordinates: y down
    ax.set_aspect("equal")
    ax.set_title(
        f"{name}: {len(sc.pickups)} pickups (blue), {len(sc.dropoffs)} dropoffs (red), "
        f"depot (green), {'a grid of lanes' if lanes.grid else 'its lanes'}",
        fontsize=9,
    )
    ax.set_xticks([])
    ax.set_yticks([])


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "scenarios.png"
    fig, axes = plt.subplots(len(SHIPPED), 1, figsize=(8, 12))
    for ax, name in zip(axes, SHIPPED):
        draw(ax, name)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
