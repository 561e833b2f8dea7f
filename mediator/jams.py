"""Congestion, seen from above, and what to do about it. Pure, stdlib.

The mediator sees what any viewer of the world sees (the world's snapshots: every agent's
position, heading and whether it waits), never an agent's learning. A **jam** is a group of at
least ``min_size`` agents, each within ``radius`` px of another of the group, of which at
least half are stuck: waiting, or moved less than ``stuck_px`` since the previous snapshot.
In each jam it designates space, one of two ways (``steer``):

- **wait** (the default): the one agent whose heading points most directly out of the group
  (away from its centroid; the lower id on a tie) **goes**, and the others **wait** until
  ``hold`` ticks after the snapshot, so that it can leave;
- **steer**: every agent of the jam is given a **heading toward free space**, straight out of
  the group (from its centroid through the agent, in whole degrees; none for an agent on the
  centroid), which it turns toward, one turn step a decision, instead of its learner's
  action until ``hold`` ticks after the snapshot: nobody stops, the jam disperses.

Agents that hear nothing do as before; an agent told to go does not give way (negotiation)
until the advice ends (``fleet.agent.negotiation.AdviceBoard``: the agents' side).
"""

from __future__ import annotations

import math

from fleet.wire.arith import atan2_deg, cos_sin_deg
from fleet.wire.messages import Advice

__all__ = [
    "HOLD",
    "MIN_SIZE",
    "Mediator",
    "RADIUS",
    "STUCK_PX",
    "groups",
]

#: The mediator's defaults: a jam is 3+ agents within 30 px of each other, half of them
#: stuck (moved under 2 px between snapshots); its advice holds 25 ticks (0.2 s at 125 Hz).
RADIUS, MIN_SIZE, STUCK_PX, HOLD = 30.0, 3, 2.0, 25


def _dist2(p, q) -> float:
    """The squared distance of two points, in products (``**`` goes through libm's pow)."""
    dx, dy = p[0] - q[0], p[1] - q[1]
    return dx * dx + dy * dy


def groups(ids: list[int], xy: list, radius: float) -> list[list[int]]:
    """Connected groups of agents closer than ``radius`` (single-link), each sorted by id, in
    order of their lowest id; a grid of ``radius`` cells keeps it linear in the agents."""
    cells: dict[tuple[int, int], list[int]] = {}
    for k, (x, y) in enumerate(xy):
        cells.setdefault((int(math.floor(x / radius)), int(math.floor(y / radius))), []).append(k)
    parent = list(range(len(ids)))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    r2 = radius * radius
    for (cx, cy), members in cells.items():
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                for b in cells.get((cx + i, cy + j), ()):
                    for a in members:
                        if a < b and _dist2(xy[a], xy[b]) < r2:
                            ra, rb = root(a), root(b)
                            if ra != rb:
                                parent[max(ra, rb)] = min(ra, rb)
    out: dict[int, list[int]] = {}
    for k in range(len(ids)):
        out.setdefault(root(k), []).append(ids[k])
    return sorted((sorted(g) for g in out.values()), key=lambda g: g[0])


class Mediator:
    """Advice from successive snapshots (``see``); keeps each agent's last position."""

    def __init__(
        self,
        radius: float = RADIUS,
        min_size: int = MIN_SIZE,
        stuck_px: float = STUCK_PX,
        hold: int = HOLD,
        steer: bool = False,
    ) -> None:
        self.radius, self.min_size, self.stuck_px, self.hold = radius, min_size, stuck_px, hold
        self.steer = steer
        self.last: dict[int, tuple[float, float]] = {}
        self.advised = self.told_to_wait = self.steered = 0

    def see(self, tick: int, ids: list[int], xy: list, heading_deg: list, waiting: list) -> Advice | None:
        """The advice for a snapshot at ``tick`` (None: no jam)."""
        prev, self.last = self.last, {aid: (p[0], p[1]) for aid, p in zip(ids, xy)}
        index = {aid: k for k, aid in enumerate(ids)}
        go, wait, steer = [], [], []
        for g in groups(ids, xy, self.radius):
            if len(g) < self.min_size:
                continue
            stuck = 0
            for aid in g:
                k = index[aid]
                p = prev.get(aid)
                if waiting[k] or (p is not None and _dist2(p, xy[k]) < self.stuck_px * self.stuck_px):
                    stuck += 1
            if 2 * stuck < len(g):
                continue  # a group passing by, not a jam
            cx = math.fsum(xy[index[a]][0] for a in g) / len(g)  # (fsum: exactly rounded, as sum()
            cy = math.fsum(xy[index[a]][1] for a in g) / len(g)  # of floats is not on every Python)
            if self.steer:
                for aid in g:
                    ox, oy = xy[index[aid]][0] - cx, xy[index[aid]][1] - cy
                    if ox != 0.0 or oy != 0.0:
                        steer.append((aid, int(math.floor(atan2_deg(oy, ox) + 0.5)) % 360))
                continue
            best, score = g[0], -math.inf
            for aid in g:
                k = index[aid]
                ox, oy = xy[k][0] - cx, xy[k][1] - cy
                norm = math.sqrt(ox * ox + oy * oy)
                c, sn = cos_sin_deg(heading_deg[k])
                s = (c * ox + sn * oy) / norm if norm > 0 else -1.0
                if s > score:
                    best, score = aid, s
            go.append(best)
            wait.extend(a for a in g if a != best)
        if not go and not steer:
            return None
        self.advised += 1
        self.told_to_wait += len(wait)
        self.steered += len(steer)
        return Advice(tick, sorted(go), sorted(wait), tick + self.hold, tuple(sorted(steer)))
