"""What viewers see of a world: ``snapshot`` (plain data for the dashboard, the recorder, the
mediator and drawing; ``Snapshots``, mixed into ``World``) and each agent's colour."""

from __future__ import annotations

import colorsys
import functools


@functools.lru_cache(maxsize=1 << 17)
def colour_of(agent_id: int) -> str:
    """A stable, well-spread colour per agent id (golden-angle hues), as '#rrggbb'."""

    h = (agent_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hls_to_rgb(h, 0.5, 0.75)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


class Snapshots:
    """Viewer output of a World (``World`` mixes this in)."""

    # ------------------------------------------------------------------ readers
    def snapshot(self) -> dict:
        """A plain-data view of the world for viewers (not for learners). The obstacles' part
        is built again only when they change (treat it as read-only)."""
        key = (self._next_obstacle_id, self.n_obstacles, self.width, self.height)
        if getattr(self, "_snap_key", None) != key:
            self._snap_key = key
            self._snap_obstacles = {
                "id": self.obs_id.tolist(),
                "xy": self.obs_xy.round(2).tolist(),
                "r": self.obs_r.tolist(),
                "border": self.obs_border.tolist(),
            }
        snap = {
            "tick": self.tick,
            "size": [self.width, self.height],
            "obstacles": self._snap_obstacles,
            "agents": {
                "id": list(self.ids),
                "colour": self._colours(),
                "xy": self.pos.round(2).tolist(),
                "heading": self.heading_deg.round(2).tolist(),
                "waiting": (self.frozen > 0).tolist(),
                "colliding": self.colliding.tolist(),
            },
        }
        if self.cargo is not None:  # a scenario's stations, bags and carts' tasks (fleet.baggage.cargo)
            snap["cargo"] = self.cargo.view(self.ids)
        return snap

    def _colours(self) -> list[str]:
        """Each agent's colour, in slot order (kept while the agents stay the same)."""
        cached = getattr(self, "_colour_cache", None)
        if cached is None or cached[0] != self.ids:
            cached = self._colour_cache = (list(self.ids), [colour_of(a) for a in self.ids])
        return list(cached[1])
