"""The lanes of a scenario as a route graph: the fleet manager's routes, which the world serves.

Real AGV fleets drive on routes a fleet manager gives them; here the world holds the graph
(``Lanes``), checks that it joins the depot to every station, and answers a cart's question
"which waypoint next, on the shortest route to my goal?" The cart still gets no map: only the
bearing and distance of that waypoint (docs/paper.md, "Baggage handling").

A scenario's own lanes (waypoints and edges) are used as given, each edge checked clear of
the walls. A scenario without lanes gets a grid of them (``GRID_STEP`` px apart, every cell's
eight neighbours joined where the segment stays clear of the walls), and each station and the
depot joined to the grid points it sees within two steps. Random obstacles are not on the
routes' minds: avoiding them is the learners' job, as in the paper.

Pure Python with only exactly rounded operations (+ - * / and sqrt), so every machine builds
the same graph and the same routes.
"""

from __future__ import annotations

import heapq
import math

from fleet.wire.errors import ConfigError
from fleet.wire.scenario import Scenario, point_segment_distance

#: The spacing of the grid of lanes a scenario without its own gets, in px.
GRID_STEP = 25.0


def segment_distance(a: tuple, b: tuple) -> float:
    """The distance between the segments a = (x0, y0, x1, y1) and b (0.0 if they cross)."""
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    d1 = _orient(ax0, ay0, ax1, ay1, bx0, by0)
    d2 = _orient(ax0, ay0, ax1, ay1, bx1, by1)
    d3 = _orient(bx0, by0, bx1, by1, ax0, ay0)
    d4 = _orient(bx0, by0, bx1, by1, ax1, ay1)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 != 0 and d2 != 0 and d3 != 0 and d4 != 0:
        return 0.0
    return min(point_segment_distance(ax0, ay0, *b), point_segment_distance(ax1, ay1, *b),
               point_segment_distance(bx0, by0, *a), point_segment_distance(bx1, by1, *a))


def _orient(x0: float, y0: float, x1: float, y1: float, px: float, py: float) -> float:
    return (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)


class _WallIndex:
    """The walls bucketed by cell, so that a segment is checked only against walls near it."""

    def __init__(self, walls, cell: float, margin: float) -> None:
        self.walls, self.cell, self.margin = list(walls), cell, margin
        self.cells: dict[tuple[int, int], list[int]] = {}
        for i, (x0, y0, x1, y1) in enumerate(self.walls):
            for key in self._keys(min(x0, x1) - margin, min(y0, y1) - margin, max(x0, x1) + margin,
                                  max(y0, y1) + margin):
                self.cells.setdefault(key, []).append(i)

    def _keys(self, lx: float, ly: float, hx: float, hy: float):
        c = self.cell
        for i in range(math.floor(lx / c), math.floor(hx / c) + 1):
            for j in range(math.floor(ly / c), math.floor(hy / c) + 1):
                yield i, j

    def clear(self, seg: tuple, margin: float) -> bool:
        """Whether the segment keeps at least ``margin`` px from every wall."""
        x0, y0, x1, y1 = seg
        near: set[int] = set()
        for key in self._keys(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)):
            near.update(self.cells.get(key, ()))
        return all(segment_distance(seg, self.walls[i]) >= margin for i in near)


class Lanes:
    """The route graph: ``nodes`` (name -> (x, y)), ``adj`` (name -> [(neighbour, length)]),
    built and checked from a scenario. ``clearance``: how far a lane keeps from a wall's line,
    in px (half an agent and an obstacle disc's radius, by default)."""

    def __init__(self, scenario: Scenario, clearance: float = 10.0, grid_step: float = GRID_STEP) -> None:
        self.scenario = scenario
        where = scenario.source or scenario.name
        walls = _WallIndex(scenario.walls, cell=max(grid_step, 50.0), margin=clearance)
        self.nodes: dict[str, tuple[float, float]] = dict(scenario.nodes())
        self.adj: dict[str, list[tuple[str, float]]] = {n: [] for n in self.nodes}
        self.grid = not scenario.edges
        if scenario.edges:
            for i, (a, b) in enumerate(scenario.edges):
                seg = (*self.nodes[a], *self.nodes[b])
                if not walls.clear(seg, clearance):
                    raise ConfigError(f"{where}: lanes.edges: the lane {a}-{b} runs into a wall "
                                      f"(closer than {clearance:g} px to one)")
                self._join(a, b)
        else:
            self._grid(walls, clearance, grid_step, where)
        self._check_connected(where)
        self._dist: dict[str, dict[str, float]] = {}
        self._next: dict[str, dict[str, str]] = {}

    def _join(self, a: str, b: str) -> None:
        (ax, ay), (bx, by) = self.nodes[a], self.nodes[b]
        dx, dy = bx - ax, by - ay
        d = math.sqrt(dx * dx + dy * dy)
        if all(n != b for n, _ in self.adj[a]):
            self.adj[a].append((b, d))
            self.adj[b].append((a, d))

    def _grid(self, walls: _WallIndex, clearance: float, step: float, where: str) -> None:
        sc = self.scenario
        lo = step if sc.border else step / 2
        nx, ny = int((sc.width - 2 * lo) // step) + 1, int((sc.height - 2 * lo) // step) + 1
        pts = {}
        for i in range(nx):
            for j in range(ny):
                x, y = lo + i * step, lo + j * step
                if all(point_segment_distance(x, y, *w) >= clearance for w in _near_walls(walls, x, y)):
                    pts[(i, j)] = name = f"g{i}_{j}"
                    self.nodes[name] = (x, y)
                    self.adj[name] = []
        for (i, j), name in pts.items():
            for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
                other = pts.get((i + di, j + dj))
                if other is not None and walls.clear((*self.nodes[name], *self.nodes[other]), clearance):
                    self._join(name, other)
        places = [s.name for s in sc.stations] + ["depot"]
        for p in places:
            px, py = self.nodes[p]
            ci, cj = round((px - lo) / step), round((py - lo) / step)
            for i in range(ci - 2, ci + 3):
                for j in range(cj - 2, cj + 3):
                    g = pts.get((i, j))
                    if g is None:
                        continue
                    gx, gy = self.nodes[g]
                    dx, dy = gx - px, gy - py
                    if dx * dx + dy * dy <= 4 * step * step and walls.clear((px, py, gx, gy), clearance):
                        self._join(p, g)
            if not self.adj[p]:
                raise ConfigError(f"{where}: {'the depot' if p == 'depot' else f'station {p!r}'} at ({px:g}, {py:g}) "
                                  f"sees no lane within {2 * step:g} px (walls all round it?)")

    def _check_connected(self, where: str) -> None:
        seen, todo = {"depot"}, ["depot"]
        while todo:
            for n, _ in self.adj[todo.pop()]:
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
        for s in self.scenario.stations:
            if s.name not in seen:
                raise ConfigError(f"{where}: lanes: no lane joins station {s.name!r} to the depot")

    # ------------------------------------------------------------------ routes
    def _tree(self, goal: str) -> tuple[dict[str, float], dict[str, str]]:
        """Dijkstra from ``goal``: every node's distance to it and its next node towards it
        (ties: the neighbour listed first, so the same routes everywhere)."""
        if goal not in self._dist:
            dist, nxt, heap, order = {goal: 0.0}, {}, [(0.0, 0, goal)], 1
            while heap:
                d, _, n = heapq.heappop(heap)
                if d > dist[n]:
                    continue
                for m, w in self.adj[n]:
                    nd = d + w
                    if nd < dist.get(m, math.inf):
                        dist[m], nxt[m] = nd, n
                        heapq.heappush(heap, (nd, order, m))
                        order += 1
            self._dist[goal], self._next[goal] = dist, nxt
        return self._dist[goal], self._next[goal]

    def length(self, a: str, b: str) -> float:
        """The length of the shortest route from place ``a`` to place ``b``, in px."""
        return self._tree(b)[0][a]

    def route(self, a: str, b: str) -> list[str]:
        """The places of the shortest route from ``a`` to ``b``, both included."""
        _, nxt = self._tree(b)
        out = [a]
        while out[-1] != b:
            out.append(nxt[out[-1]])
        return out


def _near_walls(walls: _WallIndex, x: float, y: float):
    c = walls.cell
    for i in walls.cells.get((math.floor(x / c), math.floor(y / c)), ()):
        yield walls.walls[i]
