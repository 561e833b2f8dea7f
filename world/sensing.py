"""The world's LiDAR-like sensor: every deciding agent's scan of the obstacles and agents within
its range, vectorised (``Sensor``, the world's collaborator: it reads the arrays it is given and
returns a ``Scan``, writing none of them), and ``Sensing``, what one tick's scans hold.

Bearings are measured clockwise from the heading, in [0, 360), with fleet.wire.arith's
portable arctangent; distances run centre to centre (``distance="centre"``) or to the nearest
point of the object's disc (``"surface"``). The scan lists obstacles first (ascending index),
then agents. Two ways, the same result to the bit (a test compares them): a small fleet as
dense (agent, candidate) matrices, a large one as flat pairs from two grids (compiled: kernel)."""

from __future__ import annotations

import functools
from collections import namedtuple

import numpy as np

from fleet.rules import compiled, geometry
from fleet.world import kernel
from fleet.world.state import Layout

__all__ = [
    "AGENT_GRID_MIN",
    "DENSE_PADDING",
    "DENSE_SLACK",
    "GRID_SPLIT",
    "SPLIT_AS_LISTS",
    "RowsOf",
    "Scan",
    "Sensing",
    "Sensor",
    "ragged_ranges",
]

#: From this many agents on, agents find each other through a per-tick grid instead of
#: comparing every pair (below it the all-pairs matrix is cheaper).
AGENT_GRID_MIN = 64
#: A small fleet's dense scan pads each row to the longest obstacle list; where that would
#: be more than DENSE_PADDING times the lists' own length (plus DENSE_SLACK cells), it scans
#: as pairs instead (the same numbers).
DENSE_PADDING, DENSE_SLACK = 4, 65_536
#: The obstacle grid's cells are 1/GRID_SPLIT of an agent's reach, and an agent looks at the
#: (2 GRID_SPLIT + 1)^2 cells around its own: finer cells fit the sensor's disc more tightly.
GRID_SPLIT = 2


def ragged_ranges(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flatten the ranges ``[starts[i], starts[i] + counts[i])``: (i of each element, element)."""
    total = int(counts.sum())  # portable: integers
    row = np.repeat(np.arange(len(counts)), counts)
    first = np.cumsum(counts) - counts
    return row, np.repeat(starts, counts) + (np.arange(total) - first[row])


#: The 3x3 cell offsets around an agent's cell, row by row (Sensor._agent_pairs).
_NEIGHBOURS = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=np.int64)


#: What ``Sensor.scan`` gives for some agents (its rows, in the order of the slots scanned): their
#: scans kept flat (``flat_b`` bearings and ``flat_d`` distances, row k's entries between
#: ``bounds[k]`` and ``bounds[k + 1]``), each row's nearest object in range (``nearest``, inf: none;
#: the collisions'), how many of its first entries are obstacles (``n_obstacles``, the rest are
#: agents) and, where the scan gave it, each row's nearest obstacle (``near``, inf: none; else None:
#: ``Sensing.obstacle_within`` reads the flat scans).
Scan = namedtuple("Scan", ["flat_b", "flat_d", "bounds", "nearest", "n_obstacles", "near"])
#: ``_new(Scan, (b, d, ...))`` is ``Scan(b, d, ...)`` without the Python-level ``__new__`` of a
#: namedtuple (every scan makes one)
_new = tuple.__new__


class Sensing:
    """What the world's sensor saw this tick, for the agents that decide this tick.

    ``bearings[k]`` and ``distances[k]`` are the scan of agent ``ids[k]``: one entry per
    obstacle or other agent closer than the sensor range, as plain Python floats. The scans
    are also kept flat: ``flat_b`` and ``flat_d`` (numpy), agent k's entries between
    ``bounds[k]`` and ``bounds[k + 1]``; the per-agent lists are cut from them on first use,
    so a caller that ships flat scans (to a learner host) never pays for them.
    """

    __slots__ = (
        "tick",
        "ids",
        "respawned",
        "flat_b",
        "flat_d",
        "bounds",
        "_lists",
        "n_obstacles",
        "poses",
        "goals",
        "tasks",
        "bumps",
        "near",
    )

    def __init__(
        self,
        tick: int,
        ids: list[int],
        flat_b: np.ndarray,
        flat_d: np.ndarray,
        bounds: np.ndarray,
        respawned: list[bool],
        n_obstacles: np.ndarray | None = None,
        near: np.ndarray | None = None,
    ) -> None:
        self.tick, self.ids, self.respawned = tick, ids, respawned
        self.flat_b, self.flat_d, self.bounds = flat_b, flat_d, bounds
        #: per scan, how many of its first entries are obstacles (the rest are agents)
        self.n_obstacles = n_obstacles
        #: with odometry (WorldConfig.odometry), each scanned agent's [x, y, heading (rad)]
        #: (the heading is k turn steps, k * turn_deg * D2R: a learner recovers k by rounding)
        self.poses: list | None = None
        #: in a scenario with bags, each scanned cart's goal reading: [bearing, distance] of its
        #: next waypoint (fleet.baggage.cargo)
        self.goals: list | None = None
        #: in a scenario with bags, each scanned cart's task (0 idle, 1 to a pickup, 2 loaded): an
        #: idle cart answers the stations' calls (fleet.wire.bids), from its pose (``poses``)
        self.tasks: list | None = None
        #: under ``contact = "block"``, whether each scanned cart's move was cancelled since its
        #: last decision (its bumper: ``FLAG_BUMPED``); None otherwise
        self.bumps: list | None = None
        #: each scan's nearest obstacle (inf: none), where the scan gave it (the dense scan and the
        #: compiled one do): obstacle_within's
        self.near = near
        self._lists = None

    @property
    def counts(self) -> np.ndarray:
        """Entries of each scan (``bounds``' differences)."""
        b = self.bounds
        return b[1:] - b[:-1]

    def _cut(self) -> tuple[list, list]:
        if self._lists is None:
            b_all, d_all, bl = self.flat_b.tolist(), self.flat_d.tolist(), self.bounds.tolist()
            n = len(self.ids)
            self._lists = (
                [b_all[bl[i] : bl[i + 1]] for i in range(n)],
                [d_all[bl[i] : bl[i + 1]] for i in range(n)],
            )
        return self._lists

    @property
    def bearings(self) -> list[list[float]]:
        return self._cut()[0]

    @property
    def distances(self) -> list[list[float]]:
        return self._cut()[1]

    def obstacle_within(self, rows: np.ndarray, near: float) -> np.ndarray:
        """Whether each scan of ``rows`` lists an obstacle closer than ``near`` (comparisons
        only): a small fleet's scans read as lists (fewer calls), a large one's with numpy (the
        entries that close, found in one comparison over all: few are); where the scan gave each
        row's nearest obstacle (``near``), by one comparison: all the same (``near`` is in (0, the
        range]; a surface distance is clamped to 0)."""
        if self.near is not None:
            return self.near[rows] < near
        return _obstacle_within(self.flat_d, self.bounds, self.n_obstacles, rows, near)


#: Up to this many scan entries ``obstacle_within`` reads them as lists, past it with numpy (where
#: the two cross: docs/performance.md).
SPLIT_AS_LISTS = 400


def _obstacle_within(
    fd: np.ndarray, bounds: np.ndarray, n_obstacles: np.ndarray, rows: np.ndarray, near: float
) -> np.ndarray:
    """``Sensing.obstacle_within`` on flat scans. With numpy: the entries closer than ``near``,
    the scan of each (the last whose first entry is at or before it, so an empty scan is passed
    over), and whether it is one of that scan's obstacles (they come first)."""
    if len(fd) <= SPLIT_AS_LISTS:
        first, n_obs, d = bounds[rows].tolist(), n_obstacles[rows].tolist(), fd.tolist()
        return np.array([n > 0 and min(d[lo : lo + n]) < near for lo, n in zip(first, n_obs)], dtype=bool)
    close = np.flatnonzero(fd < near)
    scan = np.searchsorted(bounds, close, side="right") - 1
    hit = np.zeros(len(bounds) - 1, dtype=bool)
    hit[scan[close - bounds[scan] < n_obstacles[scan]]] = True
    return hit[rows]


class RowsOf(Sensing):
    """The scans of some rows of another Sensing (``whole``'s rows ``slots``, ascending), their
    entries (``flat_b``, ``flat_d``, ``bounds``) cut from it on first use: ``sense_all``'s
    deciding agents, whose entries fleet.env never reads (it reads the whole), so that it does
    not pay for the cut."""

    __slots__ = ("_whole", "_slots")
    _LAZY = ("flat_b", "flat_d", "bounds")

    def __init__(
        self,
        whole: Sensing,
        slots: np.ndarray,
        ids: list[int],
        respawned: list[bool],
        n_obstacles: np.ndarray,
    ) -> None:
        super().__init__(whole.tick, ids, None, None, None, respawned, n_obstacles)
        del self.flat_b, self.flat_d, self.bounds  # (unset slots: the first read goes to __getattr__)
        self._whole, self._slots = whole, slots

    def __getattr__(self, name: str):
        if name not in RowsOf._LAZY:
            raise AttributeError(name)
        w, slots = self._whole, self._slots
        counts = w.counts
        keep = np.zeros(len(counts), dtype=bool)
        keep[slots] = True
        keep = np.repeat(keep, counts)
        bounds = np.zeros(len(slots) + 1, dtype=w.bounds.dtype)
        counts[slots].cumsum(out=bounds[1:])
        self.flat_b, self.flat_d, self.bounds = w.flat_b[keep], w.flat_d[keep], bounds
        return getattr(self, name)

    def obstacle_within(self, rows: np.ndarray, near: float) -> np.ndarray:
        return self._whole.obstacle_within(self._slots[rows], near)  # (its rows: nothing cut)


@functools.lru_cache(maxsize=8)
def _grid_arrays(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray]:
    """A gx x gy grid's last cell (x, y) and the weights (gy, 1) that number a cell, made once."""
    return np.array([gx - 1, gy - 1], dtype=np.int64), np.array([gy, 1], dtype=np.int64)


class Sensor:
    """A world's LiDAR-like sensor (``World.sensor``): ``scan`` gives some agents' scans of the
    obstacles and agents within their range, from the arrays it is given (the agents' positions
    and headings, the world's ``Layout``), and returns them as a ``Scan``; it changes nothing it
    is given. Its own state is what it keeps between scans: the obstacles' grid while the layout
    stays, a small fleet's obstacle columns while the agents' cells stay, the compiled scan's
    range thresholds while the grid's lists stay."""

    def __init__(self, config, turn_degrees: np.ndarray) -> None:
        #: the world's config (its sensor_range, agent_size and distance), and each heading k in degrees
        self.config, self.turn_degrees = config, turn_degrees
        self._grid = None  # (the layout's obstacle arrays, width and height, their grid)
        self._coords = None  # (a grid, the x, y and radius of each entry of its lists)
        self._hoods = None  # (a grid, the agents' cells' bytes, the dense scan's columns over them)
        self._reach = None  # (radii of the grid's lists' entries, the compiled scan's thresholds of them)

    # ------------------------------------------------------------------ the grids
    def grid(self, layout: Layout) -> tuple[float, int, int, np.ndarray, np.ndarray, np.ndarray]:
        """A uniform grid over the obstacles of ``layout``, built again only when they change.

        Cells are half of ``sensor_range + largest radius`` wide, so everything an agent can
        see lies in the 5x5 cells around its own. The neighbourhood lists are kept ragged
        (CSR): ``flat[start[c]:start[c] + count[c]]`` are the obstacles of cell c's 5x5
        neighbourhood, in ascending index. Ragged rather than padded, since border cells hold
        many more obstacles than the interior and padding every list to theirs would make
        interior agents test border-sized lists.
        """
        obs_xy, obs_r, width, height = layout
        kept = self._grid
        if kept is not None and kept[0] is obs_xy and kept[1] is obs_r and kept[2:4] == (width, height):
            return kept[4]
        n = len(obs_r)
        reach = self.config.sensor_range + (float(obs_r.max()) if n else 0.0)
        cell = reach / GRID_SPLIT
        gx = int(width // cell) + 1
        gy = int(height // cell) + 1
        cx = np.clip((obs_xy[:, 0] // cell).astype(np.int64), 0, gx - 1)
        cy = np.clip((obs_xy[:, 1] // cell).astype(np.int64), 0, gy - 1)
        k = np.arange(n)
        offs = np.arange(-GRID_SPLIT, GRID_SPLIT + 1)
        tx = (cx[:, None, None] + offs[None, :, None]).repeat(len(offs), axis=2)
        ty = (cy[:, None, None] + offs[None, None, :]).repeat(len(offs), axis=1)
        ok = (tx >= 0) & (tx < gx) & (ty >= 0) & (ty < gy)
        target = (tx * gy + ty)[ok]
        member = np.broadcast_to(k[:, None, None], ok.shape)[ok]
        order = np.lexsort((member, target))  # by cell, then ascending obstacle index
        flat = member[order]
        count = np.bincount(target, minlength=gx * gy)
        start = np.concatenate([[0], np.cumsum(count)[:-1]])
        grid = (cell, gx, gy, start, count, flat)
        self._grid = (obs_xy, obs_r, width, height, grid)
        return grid

    def _grid_coords(self, layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y and radius of each entry of the obstacle grid's lists (``grid``'s ``flat``),
        so a scan's pairs read them with one gather each."""
        grid = self.grid(layout)
        kept = self._coords
        if kept is None or kept[0] is not grid:
            flat = grid[5]
            kept = self._coords = (grid, (layout.obs_xy[flat, 0], layout.obs_xy[flat, 1], layout.obs_r[flat]))
        return kept[1]

    def _agent_pairs(
        self, pos: np.ndarray, deciding: np.ndarray, layout: Layout
    ) -> tuple[np.ndarray, np.ndarray]:
        """(row, slot) pairs: for each deciding agent (its row), the agents that may be in range.

        Few agents: all of them, in slot order. Many: those of the 3x3 grid cells around it,
        cells ``sensor_range + agent_size`` wide, cell by cell, in slot order within a cell.
        The agent itself is among them (the caller drops it).
        """
        around, order, start, count = self._agent_grid(pos, deciding, layout)
        cells = around.ravel()
        n_in = count[cells]
        full = n_in.nonzero()[0]
        row, idx = ragged_ranges(start[cells[full]], n_in[full])
        return full[row] // around.shape[1], order[idx]

    def _agent_grid(self, pos: np.ndarray, deciding: np.ndarray, layout: Layout) -> tuple:
        """The agents' grid for ``_agent_pairs``: (each deciding agent's cells to look in, a row
        each, in order; the agents by cell, slot order within a cell; each cell's start in it
        and its count). Few agents: one cell that holds all of them."""
        n = len(pos)
        if n < AGENT_GRID_MIN:
            return (
                np.zeros((len(deciding), 1), np.int64),
                np.arange(n),
                np.zeros(1, np.int64),
                np.full(1, n, np.int64),
            )
        cell, gx, gy = self._agent_grid_shape(layout)
        # a ring of empty cells around the world: an agent's 3x3 cells are always on the grid
        # (an agent is inside the world, so its cell is never on the ring; one outside is
        # clamped onto the world's edge cells)
        q = (pos // cell).astype(np.int64) + 1
        np.maximum(q, 1, out=q)
        np.minimum(q, (gx - 2, gy - 2), out=q)
        cid = q[:, 0] * gy + q[:, 1]
        order = np.argsort(cid, kind="stable")
        count = np.bincount(cid, minlength=gx * gy)
        start = np.cumsum(count) - count
        # the 3x3 cells around each deciding agent's, (-1, -1), (-1, 0), ... (1, 1); most are empty
        return cid[deciding][:, None] + (_NEIGHBOURS[:, 0] * gy + _NEIGHBOURS[:, 1]), order, start, count

    def _agent_grid_shape(self, layout: Layout) -> tuple[float, int, int]:
        """The agents' grid: its cells' width (``sensor_range + agent_size``), columns and rows,
        a ring of empty cells around the world included."""
        cell = self.config.sensor_range + self.config.agent_size
        return cell, int(layout.width // cell) + 3, int(layout.height // cell) + 3

    def _obstacle_lists(self, p: np.ndarray, n: int, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """(start, count) in the obstacles' grid of the list of each position's cell: its
        candidates (none without obstacles)."""
        if not len(layout.obs_r):
            return np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        cell, gx, gy, start, count = self.grid(layout)[:5]
        c = self._cells_of(p, cell, gx, gy)
        return start[c], count[c]

    def _cells_of(self, p: np.ndarray, cell: float, gx: int, gy: int) -> np.ndarray:
        """The obstacle grid's cell of each position in ``p`` (clamped to the grid)."""
        q = (p // cell).astype(np.int64)
        np.maximum(q, 0, out=q)
        last, rows = _grid_arrays(gx, gy)
        np.minimum(q, last, out=q)
        return q @ rows  # (integers: x * gy + y, exact)

    # ------------------------------------------------------------------ the scans
    def scan(self, slots: np.ndarray, pos: np.ndarray, turns: np.ndarray, layout: Layout) -> Scan:
        """The scans of the agents in ``slots`` (rows of ``pos``, every agent's position, and of
        ``turns``, their headings in turn steps) among the obstacles of ``layout`` and the other
        agents. Two ways, the same result to the bit (a test compares them): a small fleet as
        dense (agent, candidate) matrices (``scan_dense``), a large one as flat pairs
        (``scan_pairs``)."""
        if len(pos) < AGENT_GRID_MIN:
            return self.scan_dense(slots, pos, turns, layout)
        return self.scan_pairs(slots, pos, turns, layout)

    def _neighbourhoods(self, c: np.ndarray, grid: tuple, layout: Layout):
        """The dense scan's obstacle columns for agents in grid cells ``c`` (every agent's, by
        slot): (m, their x, y and radii, each padded to the longest list m, the padding's x
        infinite: no agent sees it), or None where one crowded neighbourhood would pad every row
        to it (then the pairs scan, which gives the same numbers). A function of the cells and
        the obstacles only, so the scan keeps it while neither changes (read-only)."""
        start, count, flat = grid[3:]
        cnt = count[c]
        m = int(cnt.max()) if len(c) else 0
        if len(c) * m > DENSE_PADDING * int(cnt.sum()) + DENSE_SLACK:  # portable: integers
            return None
        ar = np.arange(m)
        valid = ar < cnt[:, None]
        idx = start[c][:, None] + ar
        idx[~valid] = 0
        ok = flat[idx]
        ox = layout.obs_xy[:, 0][ok]
        ox[~valid] = np.inf  # (its distance is infinite, never within range: no mask to apply each tick)
        return m, ox, layout.obs_xy[:, 1][ok], layout.obs_r[ok]

    def scan_dense(self, slots: np.ndarray, pos: np.ndarray, turns: np.ndarray, layout: Layout) -> Scan:
        """``scan`` for a small fleet: one row per scanning agent, whose columns are the
        obstacles of its grid neighbourhood (ascending index, padded to the longest list and
        masked) and then every agent. A row's objects in range, read in row order, are its
        scan: obstacles before agents. Fewer numpy calls than the pairs, which is what a
        small fleet's scan costs."""
        cfg = self.config
        n_dec, n = len(slots), len(pos)
        p = pos.take(slots, axis=0)
        grid = self.grid(layout)
        cell, gx, gy = grid[:3]
        c = self._cells_of(pos, cell, gx, gy)  # every agent's: kept while none changes cell
        key = c.tobytes()
        hoods = self._hoods
        if hoods is None or hoods[0] is not grid or hoods[1] != key:  # (agents change cells seldom)
            hoods = self._hoods = (grid, key, self._neighbourhoods(c, grid, layout))
        if hoods[2] is None:
            return self.scan_pairs(slots, pos, turns, layout)  # one crowded neighbourhood would pad every row
        m, ox, oy, o_r = hoods[2]
        if n_dec != n:  # the scanning agents' rows (the padding stays every agent's longest: never seen)
            ox, oy, o_r = ox.take(slots, axis=0), oy.take(slots, axis=0), o_r.take(slots, axis=0)
        w = m + n
        x, y = np.empty((n_dec, w)), np.empty((n_dec, w))
        x[:, :m], x[:, m:] = ox, pos[:, 0]
        y[:, :m], y[:, m:] = oy, pos[:, 1]
        x -= p[:, 0:1]
        y -= p[:, 1:2]
        dist = np.sqrt(x * x + y * y)
        surface = cfg.distance == "surface"
        if surface:
            dist[:, :m] -= o_r
            dist[:, m:] -= cfg.agent_size / 2
        seen = dist < cfg.sensor_range
        starts = np.arange(0, (n_dec + 1) * w, w) if w else np.zeros(1, dtype=np.int64)  # rows' first entries
        agents_at = starts[:-1] + m  # ...and its first agent's
        if n_dec:  # not itself (row i's column m + its slot; no rows: no step to take)
            seen.ravel()[agents_at + slots] = False
        at = seen.ravel().nonzero()[0]  # (ascending: row by row, each row's columns in order)
        row = at // w
        d = dist.ravel()[at]
        dx, dy = x.ravel()[at], y.ravel()[at]
        b = geometry.bearings(dx, dy, self.turn_degrees[turns[slots]][row])
        bounds = at.searchsorted(starts)  # the entries before each row's first: its scan's start
        no = at.searchsorted(agents_at) - bounds[:-1]  # portable: integers (each row's obstacles seen)
        np.putmask(dist, ~seen, np.inf)
        nearest = dist.min(axis=1) if w else np.full(n_dec, np.inf)
        if surface:
            np.maximum(d, 0.0, out=d)
            np.maximum(nearest, 0.0, out=nearest)
        # each row's nearest obstacle (Sensing.near)
        near = dist[:, :m].min(axis=1, initial=np.inf)
        return _new(Scan, (b, d, bounds, nearest, no, near))

    def scan_pairs(self, slots: np.ndarray, pos: np.ndarray, turns: np.ndarray, layout: Layout) -> Scan:
        """``scan`` for a large fleet: flat (agent, candidate) pairs from the two grids, so the
        cost grows with the agents, not with agents x objects."""
        cfg = self.config
        n_dec = len(slots)
        p = pos.take(slots, axis=0)  # (take: quicker than an index, docs/performance.md)
        px, py = p[:, 0], p[:, 1]
        theta = self.turn_degrees[turns[slots]]  # headings in degrees
        rng_ = cfg.sensor_range
        # obstacles: pairs from the grid (``at``: into the grid's lists, ``_grid_coords``)
        cell, gx, gy, start, count, flat = self.grid(layout)
        fx, fy, fr = self._grid_coords(layout)
        if compiled.enabled():  # the same scan as compiled loops (world/kernel.py), to the bit
            surface, half = cfg.distance == "surface", cfg.agent_size / 2
            if (
                self._reach is None or self._reach[0] is not fr
            ):  # (the range's thresholds, kept with the grid)
                self._reach = (fr, kernel.thresholds(fr, rng_, surface, half))
            reach = self._reach[1]
            if len(pos) >= AGENT_GRID_MIN:  # (both grids compiled too, in the same call)
                return Scan._make(
                    kernel.grids_and_scan(
                        px,
                        py,
                        theta,
                        pos,
                        slots,
                        (cell, gx, gy, start, count if len(layout.obs_r) else count[:0]),
                        fx,
                        fy,
                        fr,
                        reach,
                        self._agent_grid_shape(layout),
                        rng_,
                        surface,
                        half,
                    )
                )
            o_start, o_count = self._obstacle_lists(p, n_dec, layout)
            grids = (o_start, o_count, *self._agent_grid(pos, slots, layout))
            return Scan._make(
                kernel.scan_pairs(
                    px,
                    py,
                    theta,
                    grids[0],
                    grids[1],
                    fx,
                    fy,
                    fr,
                    reach,
                    slots,
                    *grids[2:],
                    pos,
                    rng_,
                    surface,
                    half,
                )
            )
        o_start, o_count = self._obstacle_lists(p, n_dec, layout)
        o_row, at = ragged_ranges(o_start, o_count)
        # agents: pairs from their own grid (or all pairs in a small fleet), self excluded
        a_row, a_k = self._agent_pairs(pos, slots, layout)
        keep = a_k != slots[a_row]
        a_row, a_k = a_row[keep], a_k[keep]
        # both kinds of pairs in one pass (obstacles first, then agents), then put in each
        # agent's scan order: its obstacles (ascending index) before its agents
        surface = cfg.distance == "surface"
        row = np.concatenate([o_row, a_row])
        n_op = len(at)
        dx, dy = np.empty(len(row)), np.empty(len(row))  # (gathered in place: no temporaries to join)
        np.take(fx, at, out=dx[:n_op])
        np.take(pos[:, 0], a_k, out=dx[n_op:])
        dx -= px[row]
        np.take(fy, at, out=dy[:n_op])
        np.take(pos[:, 1], a_k, out=dy[n_op:])
        dy -= py[row]
        dist = np.sqrt(dx * dx + dy * dy)
        if surface:
            dist -= np.concatenate([fr[at], np.full(len(a_k), cfg.agent_size / 2)])
        seen = (dist < rng_).nonzero()[0]
        n_o = int(np.searchsorted(seen, len(o_row)))  # the seen pairs before n_o are obstacles
        row = row[seen]
        # each agent's pairs together, its obstacles first: a stable sort of two sorted runs
        order = np.argsort(row, kind="stable")
        seen = seen[order]
        row = row[order]
        d_flat = dist[seen]
        if surface:
            np.maximum(d_flat, 0.0, out=d_flat)
        dx, dy = dx[seen], dy[seen]
        b_flat = geometry.bearings(dx, dy, theta[row])  # (0 on the object's centre)
        counts = np.bincount(row, minlength=n_dec)
        # (per scanned agent: its obstacles, listed before its agents)
        no = np.bincount(row[order < n_o], minlength=n_dec)
        bounds = np.zeros(n_dec + 1, dtype=np.int64)
        counts.cumsum(out=bounds[1:])
        nearest = np.full(n_dec, np.inf)
        if len(d_flat):
            nonempty = counts.nonzero()[0]
            nearest[nonempty] = np.minimum.reduceat(d_flat, bounds[:-1][nonempty])
        # (numpy's pairs give no nearest obstacle: obstacle_within reads the flat scans)
        return _new(Scan, (b_flat, d_flat, bounds, nearest, no, None))
