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

__all__ = [
    "GRID_STEP",
    "Guide",
    "Lanes",
    "START_CELLS",
    "segment_distance",
]

#: The spacing of the grid of lanes a scenario without its own gets, in px.
GRID_STEP = 25.0
#: How far round a cart (in cells of the node index, 50 px or more) a route may begin.
START_CELLS = 2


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
    return min(
        point_segment_distance(ax0, ay0, *b),
        point_segment_distance(ax1, ay1, *b),
        point_segment_distance(bx0, by0, *a),
        point_segment_distance(bx1, by1, *a),
    )


def _orient(x0: float, y0: float, x1: float, y1: float, px: float, py: float) -> float:
    return (x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)


class _WallIndex:
    """The walls bucketed by cell, so that a segment is checked only against walls near it."""

    def __init__(self, walls, cell: float, margin: float) -> None:
        self.walls, self.cell, self.margin = list(walls), cell, margin
        self.cells: dict[tuple[int, int], list[int]] = {}
        for i, (x0, y0, x1, y1) in enumerate(self.walls):
            for key in self._keys(
                min(x0, x1) - margin, min(y0, y1) - margin, max(x0, x1) + margin, max(y0, y1) + margin
            ):
                self.cells.setdefault(key, []).append(i)

    def _keys(self, lx: float, ly: float, hx: float, hy: float):
        c = self.cell
        for i in range(math.floor(lx / c), math.floor(hx / c) + 1):
            for j in range(math.floor(ly / c), math.floor(hy / c) + 1):
                yield i, j

    def near(self, x: float, y: float) -> list:
        """The walls within the index's margin of (x, y) (and perhaps a few more)."""
        c = self.cell
        return [self.walls[i] for i in self.cells.get((math.floor(x / c), math.floor(y / c)), ())]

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
                    raise ConfigError(
                        f"{where}: lanes.edges: the lane {a}-{b} runs into a wall "
                        f"(closer than {clearance:g} px to one)"
                    )
                self._join(a, b)
        else:
            self._grid(walls, clearance, grid_step, where)
        self._check_connected(where)
        self._dist: dict[str, dict[str, float]] = {}
        self._next: dict[str, dict[str, str]] = {}
        self._walls, self._clearance = walls, clearance
        self._cell = max(grid_step, 50.0)
        self._buckets: dict[tuple[int, int], list[str]] = {}
        for n, (x, y) in self.nodes.items():
            self._buckets.setdefault((math.floor(x / self._cell), math.floor(y / self._cell)), []).append(n)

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
                if all(point_segment_distance(x, y, *w) >= clearance for w in walls.near(x, y)):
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
                raise ConfigError(
                    f"{where}: {'the depot' if p == 'depot' else f'station {p!r}'} at ({px:g}, {py:g}) "
                    f"sees no lane within {2 * step:g} px (walls all round it?)"
                )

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

    def nearest(self, x: float, y: float) -> str:
        """The nearest lane node that (x, y) sees (its segment keeps clear of the walls by half the
        clearance; the nearest at all if none does), ties by name."""
        c = self._cell
        ci, cj = math.floor(x / c), math.floor(y / c)
        best_seen = best_any = None
        reach = 0
        while True:
            ring = [
                (i, j)
                for i in range(ci - reach, ci + reach + 1)
                for j in range(cj - reach, cj + reach + 1)
                if max(abs(i - ci), abs(j - cj)) == reach
            ]
            for key in ring:
                for n in self._buckets.get(key, ()):
                    nx, ny = self.nodes[n]
                    d = (nx - x) * (nx - x) + (ny - y) * (ny - y)
                    cand = (d, n)
                    if best_any is None or cand < best_any:
                        best_any = cand
                    if (best_seen is None or cand < best_seen) and self._walls.clear(
                        (x, y, nx, ny), self._clearance / 2
                    ):
                        best_seen = cand
            # a node in a ring further out is at least (reach) cells away: stop once that is farther
            limit = reach * c
            if best_seen is not None and best_seen[0] <= limit * limit:
                return best_seen[1]
            if reach * c > self.scenario.width + self.scenario.height:
                return (best_seen or best_any)[1]
            reach += 1

    def start(self, x: float, y: float, goal: str) -> str:
        """Where a route to ``goal`` from (x, y) begins: of the nodes (x, y) sees within
        ``START_CELLS`` cells round it, the nearest it sees and that node's neighbours, the one
        that makes the whole way shortest: the straight line to it, then its route (ties by
        name). A cart that has just left a station does not go back to its centre first."""
        c = self._cell
        ci, cj = math.floor(x / c), math.floor(y / c)
        dist = self._tree(goal)[0]
        first = self.nearest(x, y)
        cands = {first, *(n for n, _ in self.adj[first])}  # (its neighbours: lanes may be long)
        for i in range(ci - START_CELLS, ci + START_CELLS + 1):
            for j in range(cj - START_CELLS, cj + START_CELLS + 1):
                cands.update(self._buckets.get((i, j), ()))
        best = None
        for n in sorted(cands):
            if n not in dist:
                continue
            nx, ny = self.nodes[n]
            if not self._walls.clear((x, y, nx, ny), self._clearance / 2):
                continue
            way = math.sqrt((nx - x) * (nx - x) + (ny - y) * (ny - y)) + dist[n]
            if best is None or way < best[0]:
                best = (way, n)
        return best[1] if best is not None else self.nearest(x, y)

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


class Guide:
    """The route server: each cart's next waypoint on the shortest route to its goal.

    A cart follows its route from the lane node that makes its way shortest
    (``Lanes.start``); a waypoint within ``reach`` px is passed and the next one given; a
    cart that has not passed a waypoint for ``patience`` ticks is re-routed from the node
    nearest it then (``reroutes`` counts them). The goal itself is the route's last point."""

    def __init__(self, lanes: Lanes, reach: float = 15.0, patience: int = 1250) -> None:
        self.lanes, self.reach, self.patience = lanes, reach, patience
        self._state: dict[int, list] = {}  # cart -> [goal, route, index, tick of the last progress]
        self.reroutes = 0

    def remaining(self, cart: int, x: float, y: float) -> float | None:
        """The length of cart ``cart``'s way to its goal from (x, y): the straight line to its
        next waypoint, then the route from there (None before it has one)."""
        st = self._state.get(cart)
        if st is None:
            return None
        goal, route, i, _ = st
        nx, ny = self.lanes.nodes[route[i]]
        return math.sqrt((nx - x) * (nx - x) + (ny - y) * (ny - y)) + self.lanes.length(route[i], goal)

    def forget(self, cart: int) -> None:
        """Cart ``cart`` has left the fleet: its route goes."""
        self._state.pop(cart, None)

    def to_state(self) -> dict:
        return {"routes": [[c, *st] for c, st in sorted(self._state.items())], "reroutes": self.reroutes}

    def restore(self, st: dict) -> None:
        """Go on from ``to_state``'s output; ValueError if it does not fit these lanes."""
        try:
            routes = {
                int(c): [str(goal), [str(n) for n in route], int(i), int(t)]
                for c, goal, route, i, t in st["routes"]
            }
            reroutes = int(st["reroutes"])
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"not the routes of a world checkpoint: {type(e).__name__}") from None
        if any(
            not 0 <= i < len(r) or any(n not in self.lanes.nodes for n in r) for _, r, i, _ in routes.values()
        ):
            raise ValueError("routes over places these lanes do not have")
        self._state, self.reroutes = routes, reroutes

    def waypoint(self, cart: int, x: float, y: float, goal: str, tick: int) -> tuple[float, float]:
        st = self._state.get(cart)
        if st is None or st[0] != goal:
            st = self._state[cart] = [goal, self.lanes.route(self.lanes.start(x, y, goal), goal), 0, tick]
        elif tick - st[3] > self.patience:
            st[1], st[2], st[3] = self.lanes.route(self.lanes.start(x, y, goal), goal), 0, tick
            self.reroutes += 1
        route, nodes, r2 = st[1], self.lanes.nodes, self.reach * self.reach
        while True:
            nx, ny = nodes[route[st[2]]]
            if (nx - x) * (nx - x) + (ny - y) * (ny - y) > r2:
                break
            st[3] = tick  # (at the goal itself: arrived, not stuck)
            if st[2] == len(route) - 1:
                break
            st[2] += 1
        return nodes[route[st[2]]]
