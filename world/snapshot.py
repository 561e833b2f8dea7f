"""What viewers see of a world: its snapshots (plain data for the dashboard, the recorder, the
mediator and drawing; ``Snapshots``, the world's collaborator, read from its public attributes)
and each agent's colour."""

from __future__ import annotations

import colorsys
import functools

import numpy as np

__all__ = ["Snapshots", "colour_of", "jam_of"]


@functools.lru_cache(maxsize=1 << 17)
def colour_of(agent_id: int) -> str:
    """A stable, well-spread colour per agent id (golden-angle hues), as '#rrggbb'."""

    h = (agent_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hls_to_rgb(h, 0.5, 0.75)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def jam_of(world) -> list[int] | None:
    """Each agent's jam (fleet.world.jams) for a snapshot: 0 none, 1 stuck (a task, unmoved for
    more than stuck_s), 2 deadlocked; None while no agent is either (the snapshot leaves it out)."""
    limit = world.jams.limit
    stuck, dead = world.still > limit, world.jammed > limit
    if not (stuck.any() or dead.any()):
        return None
    jam = stuck.astype(np.int64)
    jam[dead] = 2
    return jam.tolist()


class Snapshots:
    """A world's viewer output (``World.snapshots``; ``World.snapshot`` gives one), with what it
    keeps between snapshots: the obstacles' part while they stay, the agents' colours while the
    agents stay."""

    def __init__(self) -> None:
        self._obstacles = None  # (the layout they were read in: next id, count, size; the obstacles' part)
        self._colours = None  # (the agents' ids, their colours in slot order)

    def of(self, world) -> dict:
        """A plain-data view of ``world`` for viewers (not for learners). The obstacles' part
        is built again only when they change (treat it as read-only)."""
        key = (world.next_obstacle_id, world.n_obstacles, world.width, world.height)
        if self._obstacles is None or self._obstacles[0] != key:
            self._obstacles = (
                key,
                {
                    "id": world.obs_id.tolist(),
                    "xy": world.obs_xy.round(2).tolist(),
                    "r": world.obs_r.tolist(),
                    "border": world.obs_border.tolist(),
                },
            )
        snap = {
            "tick": world.tick,
            "size": [world.width, world.height],
            "obstacles": self._obstacles[1],
            "agents": {
                "id": list(world.ids),
                "colour": self.colours(world.ids),
                "xy": world.pos.round(2).tolist(),
                "heading": world.heading_deg.round(2).tolist(),
                "waiting": (world.frozen > 0).tolist(),
                # (in contact: within the collision distance, or, contact block, its last move cancelled)
                "colliding": (world.colliding | world.bumped).tolist(),
            },
        }
        if world.cargo is not None:  # a scenario's stations, bags and carts' tasks (fleet.baggage.cargo)
            snap["cargo"] = world.cargo.view(world.ids)
        jam = jam_of(world)
        if jam is not None:
            snap["agents"]["jam"] = jam
        return snap

    def colours(self, ids: list[int]) -> list[str]:
        """Each agent's colour, in the order of ``ids`` (kept while the agents stay the same)."""
        cached = self._colours
        if cached is None or cached[0] != ids:
            cached = self._colours = (list(ids), [colour_of(a) for a in ids])
        return list(cached[1])
