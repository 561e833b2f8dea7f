"""The world: obstacles, a border of obstacles, moving square agents, LiDAR-like sensing.

Pure and I/O-free (numpy only). One tick is always::

    sensing = world.sense()          # scans of the agents that decide this tick
    actions = {id: learner(scan)}    # anywhere: in this process or over Zenoh
    events = world.step(actions)     # rotate, translate / freeze, leaves and respawns

Frame conventions (docs/paper.md): screen coordinates, x to the right and y down, so an
angle that grows turns clockwise on screen. A heading is the direction of the
constant-speed vector V: a whole number of turn steps (``turns``, k * turn_deg degrees), so
that V is read from a table of correctly rounded constants and every machine moves an agent
to the same bit (docs/protocol.md, "Arithmetic"). A bearing is measured clockwise from the
heading, in [0, 360), by ``fleet.wire.arith``'s portable arctangent.
Distances run from the agent's centre to the object's centre by default, as formulas (3)
and (4) read (``distance="centre"``); with ``distance="surface"`` they run to the nearest point
of the object's disc (obstacles are discs, other agents discs of radius agent_size / 2),
floored at 0 inside it. An object whose centre is exactly at the agent's has bearing 0
(atan2 of two zeros is defined by no geometry, only by the zeros' signs).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from fleet.wire.actions import KEEP_GOING, N_ACTIONS, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.arith import D2R, ArrayMath, turn_table
from fleet.wire.errors import CommandError, ConfigError, Stopped
from fleet.wire.world_config import WorldConfig

# Random streams, one per purpose, each derived from the root seed (SeedSequence([seed, s])).
_STREAM_OBSTACLES = 1
_STREAM_AGENT = 2
_STREAM_ROOM = 3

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


def wrap_degrees(b: np.ndarray) -> np.ndarray:
    """``b % 360.0`` in place, to the bit (numpy's remainder: fmod, then the divisor added to a
    negative result, and +0.0 for a zero one), for a scan's bearings, which lie in (-720, 720):
    one subtraction of 360 where 360 or more, one or two additions where negative (each exact,
    or rounded once as fmod's exact result plus 360 is; a negative value may round up to 360.0,
    as numpy's does), and 0.0 added or taken away elsewhere, which turns -0.0 into +0.0 and
    leaves every other value as it is. Values outside that range go through ``np.remainder``."""
    if not len(b):
        return b
    lo, hi = float(b.min()), float(b.max())
    if not (-720.0 < lo and hi < 720.0):  # (NaN fails both)
        return np.remainder(b, 360.0, out=b)
    if hi >= 360.0:  # (first: a negative value may become 360.0 below, which stays)
        b -= (b >= 360.0) * 360.0
    b += (b < 0.0) * 360.0       # (0.0 added to the others: -0.0 becomes +0.0, the rest stay)
    if lo < -360.0:
        b += (b < 0.0) * 360.0
    return b


#: The 3x3 cell offsets around an agent's cell, row by row (World._agent_pairs).
_NEIGHBOURS = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=np.int64)


#: Each action's turn in steps, indexed by the action (World.step): left is anticlockwise.
_TURN_STEPS = np.zeros(N_ACTIONS, dtype=np.int64)
_TURN_STEPS[TURN_LEFT], _TURN_STEPS[TURN_RIGHT] = -1, 1
_TURN_STEPS.flags.writeable = False

#: The portable trigonometry over numpy arrays (fleet.wire.arith).
ARRAY_MATH = ArrayMath(np)


@functools.lru_cache(maxsize=8)
def heading_vectors(directions: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of each heading k * 360 / directions, correctly rounded; read-only."""
    c, s = (np.array(v) for v in turn_table(directions))
    c.flags.writeable = s.flags.writeable = False
    return c, s


#: The action of an agent that decided and sent none (World.step): keeps going, counted missing.
_NO_ACTION = -(2**63)

#: Candidates tried for an agent's free spot, and how many are drawn and tested at once.
SPAWN_TRIES = 2000
SPAWN_BATCH = 250
#: The spawn raster's cells (World._spawn_raster): at least this many px wide, at most about
#: this many cells.
SPAWN_RASTER, SPAWN_RASTER_CELLS = 4.0, 2_000_000
#: Points sampled to bound the room for agents (World.room_for_agents).
ROOM_SAMPLES = 100_000


class _AgentHash:
    """The agents' positions in cells as wide as the distance a new spot must keep from them,
    so that a candidate is tested against the few agents of its 3x3 cells, not all of them."""

    def __init__(self, pos: np.ndarray, half: float, margin: float) -> None:
        self.half, self.cell = half, margin + half
        self.cells: dict[tuple[int, int], list] = {}
        for p in pos:
            self.add(p)

    def add(self, p: np.ndarray) -> None:
        self.cells.setdefault((int(p[0] // self.cell), int(p[1] // self.cell)), []).append((p[0], p[1]))

    def clear(self, x: float, y: float, margin: float) -> bool:
        cx, cy = int(x // self.cell), int(y // self.cell)
        near = [q for i in (-1, 0, 1) for j in (-1, 0, 1) for q in self.cells.get((cx + i, cy + j), ())]
        if not near:
            return True
        q = np.array(near)
        dx, dy = q[:, 0] - x, q[:, 1] - y
        return bool((np.sqrt(dx * dx + dy * dy) - self.half).min() >= margin)


#: Largest radius an obstacle added at run time may have, in pixels.
MAX_OBSTACLE_RADIUS = 500.0


class Sensing:
    """What the world's sensor saw this tick, for the agents that decide this tick.

    ``bearings[k]`` and ``distances[k]`` are the scan of agent ``ids[k]``: one entry per
    obstacle or other agent closer than the sensor range, as plain Python floats. The scans
    are also kept flat: ``flat_b`` and ``flat_d`` (numpy), agent k's entries between
    ``bounds[k]`` and ``bounds[k + 1]``; the per-agent lists are cut from them on first use,
    so a caller that ships flat scans (to a learner host) never pays for them.
    """

    __slots__ = ("tick", "ids", "respawned", "flat_b", "flat_d", "bounds", "_lists", "n_obstacles", "poses")

    def __init__(self, tick: int, ids: list[int], flat_b: np.ndarray, flat_d: np.ndarray, bounds: np.ndarray,
                 respawned: list[bool], n_obstacles: np.ndarray | None = None) -> None:
        self.tick, self.ids, self.respawned = tick, ids, respawned
        self.flat_b, self.flat_d, self.bounds = flat_b, flat_d, bounds
        #: per scan, how many of its first entries are obstacles (the rest are agents)
        self.n_obstacles = n_obstacles
        #: with odometry (WorldConfig.odometry), each scanned agent's [x, y, heading (rad)]
        #: (the heading is k turn steps, k * turn_deg * D2R: a learner recovers k by rounding)
        self.poses: list | None = None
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
            self._lists = ([b_all[bl[i]:bl[i + 1]] for i in range(n)], [d_all[bl[i]:bl[i + 1]] for i in range(n)])
        return self._lists

    @property
    def bearings(self) -> list[list[float]]:
        return self._cut()[0]

    @property
    def distances(self) -> list[list[float]]:
        return self._cut()[1]


@dataclass
class TickEvents:
    """The ground truth of one tick, for the monitor (identical for every approach)."""

    tick: int
    decided: list[int] = field(default_factory=list)   # agents that took a decision step
    collided: list[int] = field(default_factory=list)  # ...closer than collision_distance
    entered: list[int] = field(default_factory=list)   # ...and were not at their last one
    left: list[int] = field(default_factory=list)      # left the environment, respawned
    moved: list[int] = field(default_factory=list)     # translated this tick
    step: float = 0.0                                  # pixels each moved agent travelled
    missing: list[int] = field(default_factory=list)   # decided but sent no action
    present: int = 0                                   # agents in the world during the tick

    @property
    def distance(self) -> float:
        return self.step * len(self.moved)


def state_lists(st: dict) -> dict:
    """A world state with numpy arrays, with each array turned into a plain list."""
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in st.items()}


def state_packed(st: dict) -> dict:
    """A world state whose arrays are numpy copies, with each array as {"dtype", "shape",
    "data" (bytes)}: a checkpoint written in a memcpy, read back exactly by ``from_state``."""
    def pack(v):
        a = np.ascontiguousarray(v, dtype=v.dtype.newbyteorder("<") if v.dtype.kind in "fi" else v.dtype)
        return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}

    return {k: pack(v) if isinstance(v, np.ndarray) else v for k, v in st.items()}


def _unpack(v, dtype):
    """An array of a world state: a list, or what ``state_packed`` made of it."""
    if isinstance(v, dict):
        if np.dtype(v["dtype"]).kind != np.dtype(dtype).kind:
            raise ValueError(f"an array of {v['dtype']}, expected {np.dtype(dtype).name}")
        return np.frombuffer(v["data"], dtype=v["dtype"]).reshape(v["shape"]).astype(dtype)
    return np.array(v, dtype=dtype)


@functools.lru_cache(maxsize=65536)
@functools.lru_cache(maxsize=1 << 17)
def colour_of(agent_id: int) -> str:
    """A stable, well-spread colour per agent id (golden-angle hues), as '#rrggbb'."""
    import colorsys

    h = (agent_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hls_to_rgb(h, 0.5, 0.75)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


class World:
    """The authoritative world of one run. See the module docstring for the tick cycle."""

    def __init__(self, config: WorldConfig, agent_ids: list[int] | None = None, stop=None) -> None:
        self.config = config
        self.width = float(config.width)
        self.height = float(config.height)
        self.tick = 0
        # Obstacles: centres, radii, stable ids, and whether they belong to the border.
        self.obs_xy = np.zeros((0, 2))
        self.obs_r = np.zeros(0)
        self.obs_id = np.zeros(0, dtype=np.int64)
        self.obs_border = np.zeros(0, dtype=bool)
        self._next_obstacle_id = 0
        rng = np.random.default_rng(np.random.SeedSequence([config.seed, _STREAM_OBSTACLES]))
        r = config.obstacle_radius
        xy = np.column_stack([
            rng.uniform(r, self.width - r, config.n_obstacles),
            rng.uniform(r, self.height - r, config.n_obstacles),
        ])
        self._append_obstacles(xy, np.full(config.n_obstacles, r), border=False)
        if config.border:
            self._build_border()
        # Agents, by slot; ids are the agents' names on the network.
        self.ids: list[int] = []
        self._slot: dict[int, int] = {}
        self.directions = config.directions  # headings: k turn steps, 0 <= k < directions
        self._cos, self._sin = heading_vectors(self.directions)
        self.pos = np.zeros((0, 2))
        self.turns = np.zeros(0, dtype=np.int64)  # heading in turn steps, clockwise on screen
        self.start_pos = np.zeros((0, 2))
        self.start_turns = np.zeros(0, dtype=np.int64)
        self.frozen = np.zeros(0, dtype=np.int64)  # ticks left in a Wait
        self.colliding = np.zeros(0, dtype=bool)   # at its last decision step
        self.respawned = np.zeros(0, dtype=bool)   # since its last decision step
        self._sensed: Sensing | None = None
        self._nearest: np.ndarray = np.zeros(0)
        self._departed: dict[int, tuple[np.ndarray, int]] = {}  # start poses of agents that left
        ids = range(config.n_agents) if agent_ids is None else agent_ids
        self.check_room(len(ids))  # a density at which free spots cannot exist: refused before placing
        self._place(ids, stop)

    # ----------------------------------------------------------------- obstacles
    def _append_obstacles(self, xy: np.ndarray, r: np.ndarray, border: bool) -> np.ndarray:
        n = len(xy)
        ids = np.arange(self._next_obstacle_id, self._next_obstacle_id + n, dtype=np.int64)
        self._next_obstacle_id += n
        self.obs_xy = np.concatenate([self.obs_xy, np.asarray(xy, float).reshape(-1, 2)])
        self.obs_r = np.concatenate([self.obs_r, np.asarray(r, float)])
        self.obs_id = np.concatenate([self.obs_id, ids])
        self.obs_border = np.concatenate([self.obs_border, np.full(n, border)])
        return ids

    def _build_border(self) -> None:
        """Lines of obstacle objects on the four edges, ``border_spacing`` apart."""
        s = self.config.border_spacing
        nx = max(1, int(round(self.width / s)))
        ny = max(1, int(round(self.height / s)))
        # k * (side / n), the last exactly the side (np.linspace's own steps, written out: its
        # code is numpy's to change between releases)
        xs = np.arange(nx + 1) * (self.width / nx)
        xs[-1] = self.width
        ys = (np.arange(ny + 1) * (self.height / ny))[1:-1]
        pts = np.concatenate([
            np.column_stack([xs, np.zeros_like(xs)]),
            np.column_stack([xs, np.full_like(xs, self.height)]),
            np.column_stack([np.zeros_like(ys), ys]),
            np.column_stack([np.full_like(ys, self.width), ys]),
        ])
        self._append_obstacles(pts, np.full(len(pts), self.config.obstacle_radius), border=True)

    def _keep_obstacles(self, keep: np.ndarray) -> None:
        self.obs_xy, self.obs_r = self.obs_xy[keep], self.obs_r[keep]
        self.obs_id, self.obs_border = self.obs_id[keep], self.obs_border[keep]

    def __contains__(self, agent_id: object) -> bool:
        """Whether an agent of that id is in the world."""
        return agent_id in self._slot

    @property
    def n_obstacles(self) -> int:
        """Obstacles of every kind, the border included."""
        return len(self.obs_r)

    def add_obstacle(self, x: float, y: float, radius: float | None = None) -> int:
        """Add a disc obstacle at (x, y) (inside the environment); returns its id."""
        r = self.config.obstacle_radius if radius is None else radius
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (x, y, r)):
            raise CommandError(f"obstacle position and radius must be finite numbers, got ({x!r}, {y!r}, r={r!r})")
        if not (0 <= x <= self.width and 0 <= y <= self.height):
            raise CommandError(
                f"obstacle at ({x:g}, {y:g}) is outside the {self.width:g}x{self.height:g} environment"
            )
        if not (0 < r <= MAX_OBSTACLE_RADIUS):
            raise CommandError(f"obstacle radius must be in (0, {MAX_OBSTACLE_RADIUS:g}], got {r:g}")
        return int(self._append_obstacles(np.array([[x, y]]), np.array([r]), border=False)[0])

    def remove_obstacle(self, obstacle_id: int | None = None, x: float | None = None,
                        y: float | None = None, within: float = 30.0) -> int:
        """Remove an obstacle by id, or the nearest one to (x, y) within ``within`` px."""
        if obstacle_id is not None:
            hit = np.nonzero(self.obs_id == obstacle_id)[0]
            if len(hit) == 0:
                raise CommandError(f"no obstacle with id {obstacle_id!r}")
            k = int(hit[0])
        else:
            if x is None or y is None or not all(math.isfinite(v) for v in (x, y)):
                raise CommandError("remove needs an obstacle id or a finite position (x, y)")
            if self.n_obstacles == 0:
                raise CommandError("there is no obstacle to remove")
            dx, dy = self.obs_xy[:, 0] - x, self.obs_xy[:, 1] - y
            d = np.sqrt(dx * dx + dy * dy) - self.obs_r
            k = int(np.argmin(d))
            if d[k] > within:
                raise CommandError(f"no obstacle within {within:g} px of ({x:g}, {y:g})")
        oid = int(self.obs_id[k])
        self._keep_obstacles(np.arange(self.n_obstacles) != k)
        return oid

    def resize(self, width: float, height: float) -> dict:
        """Change the environment's size at run time.

        Random and user obstacles outside the new area are removed, the border is rebuilt
        on the new edges, and an agent outside it (or whose start is outside it) is moved
        to a free spot inside, which becomes its new start; moving it is not a leave.
        """
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (width, height)):
            raise CommandError(f"size must be finite numbers, got {width!r}x{height!r}")
        probe = self.config  # reuse the config's bounds check
        try:
            probe.replace(width=float(width), height=float(height))
        except Exception as e:  # ConfigError: re-raise as a refused command
            raise CommandError(f"resize refused: {e}") from None
        self.width, self.height = float(width), float(height)
        inside = ((self.obs_xy[:, 0] >= 0) & (self.obs_xy[:, 0] <= self.width)
                  & (self.obs_xy[:, 1] >= 0) & (self.obs_xy[:, 1] <= self.height))
        removed = int(np.sum(~inside & ~self.obs_border))  # portable: integers
        self._keep_obstacles(inside & ~self.obs_border)
        if self.config.border:
            self._build_border()
        moved = []
        for aid in self.ids:
            k = self._slot[aid]
            if not (self._inside(self.pos[k]) and self._inside(self.start_pos[k])):
                near = _AgentHash(self.pos, self.config.agent_size / 2, 2 * self.config.collision_distance)
                spot = self._free_spot(self._agent_rng(aid, salt=self.tick + 1), near)
                self.pos[k] = self.start_pos[k] = spot
                moved.append(aid)
        return {"removed_obstacles": removed, "moved_agents": moved}

    # -------------------------------------------------------------------- agents
    def _agent_rng(self, agent_id: int, salt: int = 0) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.config.seed, _STREAM_AGENT, agent_id, salt]))

    def _inside(self, p: np.ndarray) -> bool:
        return bool(0 <= p[0] < self.width and 0 <= p[1] < self.height)

    def _free_spot(self, rng: np.random.Generator, near: "_AgentHash", tries: int = SPAWN_TRIES) -> np.ndarray:
        """A random point at least twice the collision distance from every obstacle's disc and
        every agent (``near`` holds their positions); after ``tries`` candidates, the last one
        (crowded: the learner will have to cope).

        Candidates are drawn and tested against the obstacles in batches, through the obstacle
        grid; the generator is left exactly where drawing them one by one would leave it, so the
        spots (and every run's digest) do not depend on the batching."""
        margin = 2 * self.config.collision_distance
        lo = min(margin, self.width / 4), min(margin, self.height / 4)
        sx, sy = (self.width - lo[0]) - lo[0], (self.height - lo[1]) - lo[1]
        p = np.array([self.width / 2, self.height / 2])
        drawn = 0
        while drawn < tries:
            b = min(SPAWN_BATCH, tries - drawn)
            state = rng.bit_generator.state
            u = rng.random(2 * b)
            xs, ys = lo[0] + sx * u[0::2], lo[1] + sy * u[1::2]
            for j in np.flatnonzero(self._clear_of_obstacles(xs, ys, margin)).tolist():
                if near.clear(xs[j], ys[j], margin):
                    rng.bit_generator.state = state
                    rng.random(2 * (j + 1))  # as if the candidates had been drawn one by one
                    return np.array([xs[j], ys[j]])
            drawn += b
            p = np.array([xs[-1], ys[-1]])
        return p

    def _spawn_index(self, margin: float) -> tuple:
        """A grid over the obstacles with cells ``margin`` + the largest radius wide, and each
        cell's 3x3 neighbourhood as ragged lists: every obstacle that can be within ``margin`` of
        a point lies in the neighbourhood of the point's cell (rebuilt when the obstacles change)."""
        key = (self._next_obstacle_id, self.n_obstacles, self.width, self.height, margin)
        if getattr(self, "_spawn_key", None) == key:
            return self._spawn_cache
        cell = margin + float(self.obs_r.max())
        gx, gy = int(self.width // cell) + 1, int(self.height // cell) + 1
        cx = np.clip((self.obs_xy[:, 0] // cell).astype(np.int64), 0, gx - 1)
        cy = np.clip((self.obs_xy[:, 1] // cell).astype(np.int64), 0, gy - 1)
        offs = np.array([-1, 0, 1])
        tx = (cx[:, None, None] + offs[None, :, None]).repeat(3, axis=2)
        ty = (cy[:, None, None] + offs[None, None, :]).repeat(3, axis=1)
        ok = (tx >= 0) & (tx < gx) & (ty >= 0) & (ty < gy)
        target = (tx * gy + ty)[ok]
        member = np.broadcast_to(np.arange(self.n_obstacles)[:, None, None], ok.shape)[ok]
        order = np.lexsort((member, target))
        count = np.bincount(target, minlength=gx * gy)
        self._spawn_key = key
        self._spawn_cache = (cell, gx, gy, np.concatenate([[0], np.cumsum(count)[:-1]]), count, member[order])
        return self._spawn_cache

    def _clearance(self, xs: np.ndarray, ys: np.ndarray, margin: float) -> np.ndarray:
        """Each point's distance to the nearest obstacle's disc, among those of its spawn-grid
        neighbourhood (inf when none is there: then every disc is more than ``margin`` away)."""
        n = len(xs)
        out = np.full(n, np.inf)
        if not self.n_obstacles or not n:
            return out
        cell, gx, gy, start, count, flat = self._spawn_index(margin)
        c = (np.clip((xs // cell).astype(np.int64), 0, gx - 1) * gy + np.clip((ys // cell).astype(np.int64), 0, gy - 1))
        cnt = count[c]
        row, pos = ragged_ranges(start[c], cnt)
        if len(pos):
            k = flat[pos]
            dx, dy = self.obs_xy[k, 0] - xs[row], self.obs_xy[k, 1] - ys[row]
            d = np.sqrt(dx * dx + dy * dy) - self.obs_r[k]
            nz = np.flatnonzero(cnt)
            out[nz] = np.minimum.reduceat(d, (np.cumsum(cnt) - cnt)[nz])
        return out

    def _spawn_raster(self, margin: float, candidates: int):
        """Cells of ``SPAWN_RASTER`` px or more over the world, each marked if every point in it
        is closer than ``margin`` to an obstacle's disc (its centre is closer than margin less
        half its diagonal, the distance being 1-Lipschitz): candidates falling there need no
        exact test. Built once enough candidates were tested for it to pay (None until then)."""
        key = (self._next_obstacle_id, self.n_obstacles, self.width, self.height, margin)
        if getattr(self, "_raster_key", None) != key:
            self._raster_key, self._raster, self._raster_tested = key, None, 0
        if self._raster is None:
            g = max(SPAWN_RASTER, math.sqrt(self.width * self.height / SPAWN_RASTER_CELLS))
            nx, ny = int(math.ceil(self.width / g)), int(math.ceil(self.height / g))
            self._raster_tested += candidates
            if self._raster_tested < nx * ny // 4:
                return None
            cx = (np.arange(nx) + 0.5) * g
            blocked = np.empty((nx, ny), dtype=bool)
            cy = (np.arange(ny) + 0.5) * g
            rows = max(1, 1_000_000 // ny)
            for i in range(0, nx, rows):                 # in slabs: bounded memory
                xs = np.repeat(cx[i:i + rows], ny)
                ys = np.tile(cy, len(cx[i:i + rows]))
                blocked[i:i + rows] = (self._clearance(xs, ys, margin) < margin - 0.7072 * g).reshape(-1, ny)
            self._raster = (g, nx, ny, blocked)
        return self._raster

    def _clear_of_obstacles(self, xs: np.ndarray, ys: np.ndarray, margin: float) -> np.ndarray:
        """For each candidate, whether every obstacle's disc is at least ``margin`` away
        (exactly: the raster only skips candidates that are surely too close)."""
        n = len(xs)
        if not self.n_obstacles:
            return np.ones(n, dtype=bool)
        raster = self._spawn_raster(margin, n)
        if raster is None:
            return self._clearance(xs, ys, margin) >= margin
        g, nx, ny, blocked = raster
        ok = ~blocked[np.clip((xs // g).astype(np.int64), 0, nx - 1), np.clip((ys // g).astype(np.int64), 0, ny - 1)]
        idx = np.flatnonzero(ok)
        if len(idx):
            ok[idx] = self._clearance(xs[idx], ys[idx], margin) >= margin
        return ok

    def room_for_agents(self, obstacles: bool = True, samples: int = ROOM_SAMPLES) -> int:
        """An upper bound on how many agents can each get a free spot (``_free_spot``): among
        this world's obstacles, or (``obstacles=False``) in its area alone.

        A free spot keeps ``2 collision_distance`` (m) from every obstacle's disc and from the
        sides, and an agent's centre keeps ``s = m + agent_size / 2`` from the others'. So discs
        of radius s/2 around the spots are disjoint, and each lies in the region D of points
        within s/2 of a free spot: inside the sides' margin less s/2 and, with ``obstacles``, at
        least ``m - s/2`` from every obstacle's disc. Hence n pi (s/2)^2 <= area(D); D's area is
        estimated from ``samples`` points (a generator of its own) and taken at the upper end of
        a 4-sigma interval. Above the bound, free spots cannot exist for every agent; below it
        they may (random placement fills about 55-60% of a packing)."""
        c = self.config
        m = 2 * c.collision_distance
        half_s = (m + c.agent_size / 2) / 2
        lo = min(m, self.width / 4), min(m, self.height / 4)
        x0, y0 = max(0.0, lo[0] - half_s), max(0.0, lo[1] - half_s)
        x1, y1 = min(self.width, self.width - lo[0] + half_s), min(self.height, self.height - lo[1] + half_s)
        box = (x1 - x0) * (y1 - y0)
        clearance = m - half_s
        f = 1.0
        if obstacles and self.n_obstacles and clearance + float(self.obs_r.max()) > 0:
            rng = np.random.default_rng(np.random.SeedSequence([c.seed, _STREAM_ROOM]))
            u = rng.random((samples, 2))
            free = self._clearance(x0 + (x1 - x0) * u[:, 0], y0 + (y1 - y0) * u[:, 1], clearance) >= clearance
            f = np.count_nonzero(free) / samples
            f = min(1.0, f + 4 * math.sqrt(f * (1 - f) / samples) + 1 / samples)
        return int(box * f / (math.pi * half_s * half_s))

    def check_room(self, n_agents: int) -> None:
        """ConfigError (one line) if ``n_agents`` cannot each get a spot clear of the others in
        this area, whatever the obstacles (``room_for_agents(obstacles=False)``). Between that
        and the room the obstacles leave, the world is crowded: agents that find no free spot
        start at their last candidate (``_free_spot``), closer to obstacles."""
        if n_agents <= 0:
            return
        most = self.room_for_agents(obstacles=False)
        if n_agents > most:
            c = self.config
            m = 2 * c.collision_distance
            raise ConfigError(
                f"{n_agents} agents cannot each get a spot {m + c.agent_size / 2:g} px from the others in "
                f"{self.width:g}x{self.height:g} px: at most {most} fit ({most / (self.width * self.height) * 1e6:.0f} "
                f"per million px^2); give a larger --size or fewer --agents")

    def _place(self, agent_ids, stop=None) -> None:
        """Add agents at free spots, in order; each one's spot and heading follow from (seed, id).
        ``stop`` (a threading.Event) set meanwhile: Stopped (placing 100,000 agents takes a while)."""
        near = _AgentHash(self.pos, self.config.agent_size / 2, 2 * self.config.collision_distance)
        new_ids, spots, headings = [], [], []
        for agent_id in agent_ids:
            if stop is not None and len(new_ids) % 256 == 0 and stop.is_set():
                raise Stopped("stopped while placing the agents")
            if not isinstance(agent_id, int) or isinstance(agent_id, bool) or agent_id < 0:
                raise CommandError(f"agent id must be a non-negative integer, got {agent_id!r}")
            if agent_id in self._slot or agent_id in new_ids:
                raise CommandError(f"agent {agent_id} is already in the world")
            if agent_id in self._departed:  # a returning agent (a restart) keeps its start pose
                p, theta = self._departed.pop(agent_id)
                p = p.copy()
            else:
                rng = self._agent_rng(agent_id)
                p = self._free_spot(rng, near)
                theta = int(rng.integers(self.directions))  # a heading of the lattice, uniformly
            near.add(p)
            new_ids.append(agent_id)
            spots.append(p)
            headings.append(theta)
        if not new_ids:
            return
        n = len(new_ids)
        for aid in new_ids:
            self._slot[aid] = len(self.ids)
            self.ids.append(aid)
        xy = np.array(spots).reshape(n, 2)
        self.pos = np.concatenate([self.pos, xy])
        self.start_pos = np.concatenate([self.start_pos, xy])
        self.turns = np.concatenate([self.turns, np.array(headings, dtype=np.int64)])
        self.start_turns = np.concatenate([self.start_turns, np.array(headings, dtype=np.int64)])
        self.frozen = np.concatenate([self.frozen, np.zeros(n, dtype=np.int64)])
        self.colliding = np.concatenate([self.colliding, np.zeros(n, dtype=bool)])
        self.respawned = np.concatenate([self.respawned, np.zeros(n, dtype=bool)])
        self._sensed = None

    def add_agent(self, agent_id: int) -> None:
        """Place a new agent at a free spot; the spot and heading follow from (seed, id)."""
        self._place([agent_id])

    def add_agents(self, agent_ids) -> None:
        """``add_agent`` for each, in order, in one pass (the same spots: a world starting with
        thousands of agents places them in linear time, not one array copy per agent)."""
        self._place(list(agent_ids))

    def remove_agent(self, agent_id: int) -> None:
        """Take an agent out of the world (it left the fleet)."""
        if agent_id not in self._slot:
            raise CommandError(f"no agent {agent_id} in the world")
        k = self._slot.pop(agent_id)
        self._departed[agent_id] = (self.start_pos[k].copy(), int(self.start_turns[k]))
        self.ids.pop(k)
        keep = np.arange(len(self.turns)) != k
        for name in ("pos", "start_pos", "turns", "start_turns", "frozen", "colliding", "respawned"):
            setattr(self, name, getattr(self, name)[keep])
        self._slot = {aid: i for i, aid in enumerate(self.ids)}
        self._sensed = None

    # ------------------------------------------------------------------ the tick
    def _index(self) -> tuple[float, int, int, np.ndarray, np.ndarray, np.ndarray]:
        """A uniform grid over the obstacles, rebuilt only when they change.

        Cells are half of ``sensor_range + largest radius`` wide, so everything an agent can
        see lies in the 5x5 cells around its own. The neighbourhood lists are kept ragged
        (CSR): ``flat[start[c]:start[c] + count[c]]`` are the obstacles of cell c's 5x5
        neighbourhood, in ascending index. Ragged rather than padded, since border cells hold
        many more obstacles than the interior and padding every list to theirs would make
        interior agents test border-sized lists.
        """
        key = (self._next_obstacle_id, self.n_obstacles, self.width, self.height)
        if getattr(self, "_index_key", None) == key:
            return self._index_cache
        reach = self.config.sensor_range + (float(self.obs_r.max()) if self.n_obstacles else 0.0)
        cell = reach / GRID_SPLIT
        gx = int(self.width // cell) + 1
        gy = int(self.height // cell) + 1
        cx = np.clip((self.obs_xy[:, 0] // cell).astype(np.int64), 0, gx - 1)
        cy = np.clip((self.obs_xy[:, 1] // cell).astype(np.int64), 0, gy - 1)
        k = np.arange(self.n_obstacles)
        offs = np.arange(-GRID_SPLIT, GRID_SPLIT + 1)
        tx = (cx[:, None, None] + offs[None, :, None]).repeat(len(offs), axis=2)
        ty = (cy[:, None, None] + offs[None, None, :]).repeat(len(offs), axis=1)
        ok = (tx >= 0) & (tx < gx) & (ty >= 0) & (ty < gy)
        target = (tx * gy + ty)[ok]
        member = np.broadcast_to(k[:, None, None], ok.shape)[ok]
        order = np.lexsort((member, target))          # by cell, then ascending obstacle index
        flat = member[order]
        count = np.bincount(target, minlength=gx * gy)
        start = np.concatenate([[0], np.cumsum(count)[:-1]])
        self._index_key = key
        self._index_cache = (cell, gx, gy, start, count, flat)
        return self._index_cache

    def _index_coords(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y and radius of each entry of the obstacle grid's lists (``_index``'s ``flat``),
        so a scan's pairs read them with one gather each."""
        index = self._index()
        if getattr(self, "_coords_of", None) is not index:
            flat = index[5]
            self._coords_of = index
            self._coords = (self.obs_xy[flat, 0], self.obs_xy[flat, 1], self.obs_r[flat])
        return self._coords

    def _agent_pairs(self, deciding: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, slot) pairs: for each deciding agent (its row), the agents that may be in range.

        Few agents: all of them, in slot order. Many: those of the 3x3 grid cells around it,
        cells ``sensor_range + agent_size`` wide, cell by cell, in slot order within a cell.
        The agent itself is among them (the caller drops it).
        """
        n, n_dec = len(self.ids), len(deciding)
        if n < AGENT_GRID_MIN:
            return np.repeat(np.arange(n_dec), n), np.tile(np.arange(n), n_dec)
        cell = self.config.sensor_range + self.config.agent_size
        gx = int(self.width // cell) + 3
        gy = int(self.height // cell) + 3
        # a ring of empty cells around the world: an agent's 3x3 cells are always on the grid
        # (an agent is inside the world, so its cell is never on the ring; one outside is
        # clamped onto the world's edge cells)
        q = (self.pos // cell).astype(np.int64) + 1
        np.maximum(q, 1, out=q)
        np.minimum(q, (gx - 2, gy - 2), out=q)
        cid = q[:, 0] * gy + q[:, 1]
        order = np.argsort(cid, kind="stable")
        count = np.bincount(cid, minlength=gx * gy)
        start = np.cumsum(count) - count
        # the 3x3 cells around each deciding agent's, (-1, -1), (-1, 0), ... (1, 1); most are empty
        cells = (cid[deciding][:, None] + (_NEIGHBOURS[:, 0] * gy + _NEIGHBOURS[:, 1])).ravel()
        n_in = count[cells]
        full = n_in.nonzero()[0]
        row, idx = ragged_ranges(start[cells[full]], n_in[full])
        return full[row] // 9, order[idx]

    def sense(self) -> Sensing:
        """Scan, vectorised, for every agent that decides this tick (not in a Wait).

        Candidates are the obstacles of the agent's grid neighbourhood and the agents near it
        (all of them in a small fleet), as flat (agent, candidate) pairs; distances and
        bearings are computed on those pairs, so the cost grows with the agents, not with
        agents x objects. The scan lists obstacles first (ascending index), then agents.
        """
        deciding = np.nonzero(self.frozen == 0)[0]
        b_flat, d_flat, bounds, nearest = self._scan(deciding)
        self._nearest = nearest  # the nearest object in range (inf: none), for collisions
        ids = [self.ids[k] for k in deciding.tolist()]
        respawned = self.respawned[deciding].tolist()
        self.respawned[deciding] = False
        self._deciding = deciding
        self._sensed = Sensing(self.tick, ids, b_flat, d_flat, bounds, respawned, self._scan_obstacles)
        if self.config.odometry:
            self._sensed.poses = self.poses_of(deciding)
        return self._sensed

    @property
    def heading(self) -> np.ndarray:
        """Each agent's heading in radians (k turn steps * turn_deg * D2R), for viewers and
        odometry; the world's own state is ``turns``."""
        return self.heading_deg * D2R

    @property
    def heading_deg(self) -> np.ndarray:
        """Each agent's heading in degrees, k turn steps * turn_deg."""
        return self.turns * float(self.config.turn_deg)

    def poses_of(self, slots: np.ndarray) -> list:
        """[x, y, heading in radians] of the agents in ``slots``: their odometry."""
        return np.column_stack((self.pos[slots], self.turns[slots] * float(self.config.turn_deg) * D2R)).tolist()

    def sense_all(self) -> tuple[Sensing, Sensing]:
        """``sense()`` and ``look()`` of every agent in one scan: (the deciding agents' Sensing,
        exactly what ``sense()`` returns and with its effects, and every agent's, in slot order,
        waiting ones too). An agent's scan does not depend on who else is scanned, so the
        deciding part is cut from the whole."""
        n = len(self.ids)
        every = np.arange(n, dtype=np.int64)
        b_flat, d_flat, bounds, nearest = self._scan(every)
        no = self._scan_obstacles
        respawned_all = self.respawned.tolist()
        whole = Sensing(self.tick, list(self.ids), b_flat, d_flat, bounds, respawned_all, no)
        mask = self.frozen == 0
        deciding = np.nonzero(mask)[0]
        if len(deciding) == n:
            part = Sensing(self.tick, list(self.ids), b_flat, d_flat, bounds, respawned_all, no)
        else:
            counts = np.diff(bounds)
            keep = np.repeat(mask, counts)
            sub = counts[mask]
            sub_bounds = np.concatenate([[0], np.cumsum(sub)]).astype(bounds.dtype)
            part = Sensing(self.tick, [self.ids[k] for k in deciding.tolist()], b_flat[keep], d_flat[keep], sub_bounds,
                           self.respawned[deciding].tolist(), no[mask])
        self._nearest = nearest[mask]
        self.respawned[deciding] = False
        self._deciding = deciding
        self._sensed = part
        if self.config.odometry:
            part.poses = self.poses_of(deciding)
        return part, whole

    def look(self, slots: np.ndarray) -> Sensing:
        """The scans of the agents in ``slots`` (any of them, waiting or not), with no effect on
        the world: what their sensors would say now (viewers, environments' observations)."""
        slots = np.asarray(slots, dtype=np.int64)
        b_flat, d_flat, bounds, _ = self._scan(slots)
        return Sensing(self.tick, [self.ids[k] for k in slots.tolist()], b_flat, d_flat, bounds,
                       self.respawned[slots].tolist(), self._scan_obstacles)

    def _cells_of(self, p: np.ndarray, cell: float, gx: int, gy: int) -> np.ndarray:
        """The obstacle grid's cell of each position in ``p`` (clamped to the grid)."""
        q = (p // cell).astype(np.int64)
        np.maximum(q, 0, out=q)
        np.minimum(q, (gx - 1, gy - 1), out=q)
        return q[:, 0] * gy + q[:, 1]

    def _scan(self, deciding: np.ndarray) -> tuple:
        """(flat bearings, flat distances, bounds, nearest distance) of the agents in slots
        ``deciding``: the sensor's work, pure. Two ways, the same result to the bit (a test
        compares them): a small fleet as dense (agent, candidate) matrices, a large one as
        flat pairs."""
        if len(self.ids) < AGENT_GRID_MIN:
            return self._scan_dense(deciding)
        return self._scan_pairs(deciding)

    def _scan_dense(self, deciding: np.ndarray) -> tuple:
        """``_scan`` for a small fleet: one row per scanning agent, whose columns are the
        obstacles of its grid neighbourhood (ascending index, padded to the longest list and
        masked) and then every agent. A row's objects in range, read in row order, are its
        scan: obstacles before agents. Fewer numpy calls than the pairs, which is what a
        small fleet's scan costs."""
        cfg = self.config
        n_dec, n = len(deciding), len(self.ids)
        p = self.pos[deciding]
        cell, gx, gy, start, count, flat = self._index()
        c = self._cells_of(p, cell, gx, gy)
        cnt = count[c]
        m = int(cnt.max()) if n_dec else 0
        if n_dec * m > DENSE_PADDING * int(cnt.sum()) + DENSE_SLACK:  # portable: integers
            return self._scan_pairs(deciding)  # one crowded neighbourhood would pad every row to it
        ar = np.arange(m)
        valid = ar < cnt[:, None]
        idx = start[c][:, None] + ar
        idx[~valid] = 0
        ok = flat[idx]
        w = m + n
        x, y = np.empty((n_dec, w)), np.empty((n_dec, w))
        x[:, :m], x[:, m:] = self.obs_xy[:, 0][ok], self.pos[:, 0]
        y[:, :m], y[:, m:] = self.obs_xy[:, 1][ok], self.pos[:, 1]
        x -= p[:, 0:1]
        y -= p[:, 1:2]
        dist = np.sqrt(x * x + y * y)
        surface = cfg.distance == "surface"
        if surface:
            dist[:, :m] -= self.obs_r[ok]
            dist[:, m:] -= cfg.agent_size / 2
        seen = dist < cfg.sensor_range
        seen[:, :m] &= valid
        seen[np.arange(n_dec), m + deciding] = False  # not itself
        at = seen.ravel().nonzero()[0]
        row = at // w
        d = dist.ravel()[at]
        dx, dy = x.ravel()[at], y.ravel()[at]
        b = ARRAY_MATH.atan2_deg(dy, dx)
        b -= self.turns[deciding][row] * float(cfg.turn_deg)
        wrap_degrees(b)
        b[b >= 360.0] = 0.0  # -tiny % 360 rounds up to 360.0
        b[(dx == 0.0) & (dy == 0.0)] = 0.0  # on the object's centre: bearing 0, not the zeros' signs
        counts = np.bincount(row, minlength=n_dec)
        no = np.bincount(row[at - row * w < m], minlength=n_dec)
        bounds = np.zeros(n_dec + 1, dtype=np.int64)
        np.cumsum(counts, out=bounds[1:])
        dist[~seen] = np.inf
        nearest = dist.min(axis=1) if w else np.full(n_dec, np.inf)
        if surface:
            np.maximum(d, 0.0, out=d)
            np.maximum(nearest, 0.0, out=nearest)
        self._scan_obstacles = no
        return b, d, bounds, nearest

    def _scan_pairs(self, deciding: np.ndarray) -> tuple:
        """``_scan`` for a large fleet: flat (agent, candidate) pairs from the two grids, so the
        cost grows with the agents, not with agents x objects."""
        cfg = self.config
        n_dec = len(deciding)
        p = self.pos[deciding]
        px, py = p[:, 0], p[:, 1]
        theta = self.turns[deciding] * float(cfg.turn_deg)  # headings in degrees
        rng_ = cfg.sensor_range
        # obstacles: pairs from the grid (``pos``: into the grid's lists, ``_index_coords``)
        cell, gx, gy, start, count, flat = self._index()
        if self.n_obstacles:
            c = self._cells_of(p, cell, gx, gy)
            o_row, pos = ragged_ranges(start[c], count[c])
        else:
            o_row = pos = np.zeros(0, dtype=np.int64)
        fx, fy, fr = self._index_coords()
        # agents: pairs from their own grid (or all pairs in a small fleet), self excluded
        a_row, a_k = self._agent_pairs(deciding)
        keep = a_k != deciding[a_row]
        a_row, a_k = a_row[keep], a_k[keep]
        # both kinds of pairs in one pass (obstacles first, then agents), then put in each
        # agent's scan order: its obstacles (ascending index) before its agents
        surface = cfg.distance == "surface"
        row = np.concatenate([o_row, a_row])
        n_op = len(pos)
        dx, dy = np.empty(len(row)), np.empty(len(row))  # (gathered in place: no temporaries to join)
        np.take(fx, pos, out=dx[:n_op])
        np.take(self.pos[:, 0], a_k, out=dx[n_op:])
        dx -= px[row]
        np.take(fy, pos, out=dy[:n_op])
        np.take(self.pos[:, 1], a_k, out=dy[n_op:])
        dy -= py[row]
        dist = np.sqrt(dx * dx + dy * dy)
        if surface:
            dist -= np.concatenate([fr[pos], np.full(len(a_k), cfg.agent_size / 2)])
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
        b_flat = ARRAY_MATH.atan2_deg(dy, dx)
        b_flat -= theta[row]
        wrap_degrees(b_flat)
        b_flat[b_flat >= 360.0] = 0.0  # -tiny % 360 rounds up to 360.0
        b_flat[(dx == 0.0) & (dy == 0.0)] = 0.0  # on the object's centre: bearing 0, not the zeros' signs
        counts = np.bincount(row, minlength=n_dec)
        no = np.bincount(row[order < n_o], minlength=n_dec)
        bounds = np.zeros(n_dec + 1, dtype=np.int64)
        np.cumsum(counts, out=bounds[1:])
        nearest = np.full(n_dec, np.inf)
        if len(d_flat):
            nonempty = counts.nonzero()[0]
            nearest[nonempty] = np.minimum.reduceat(d_flat, bounds[:-1][nonempty])
        self._scan_obstacles = no  # (per scanned agent: its obstacles, listed before its agents)
        return b_flat, d_flat, bounds, nearest

    def step(self, actions: dict[int, int]) -> TickEvents:
        """Apply each deciding agent's action, translate, respawn leavers, advance the tick.

        An agent that decided this tick but has no entry in ``actions`` keeps going (no
        turn, one step forward). Unknown ids and actions of agents in a Wait are ignored.
        """
        cfg = self.config
        if self._sensed is None or self._sensed.tick != self.tick:
            self.sense()
        deciding = self._deciding
        ev = TickEvents(tick=self.tick, step=cfg.speed, present=len(self.ids))
        # Ground truth of the decision steps of this tick (collision threshold of Algorithm 2).
        ev.decided = list(self._sensed.ids)
        hit = self._nearest < cfg.collision_distance
        ev.collided = [self.ids[k] for k in deciding[hit].tolist()]
        ev.entered = [self.ids[k] for k in deciding[hit & ~self.colliding[deciding]].tolist()]
        self.colliding[deciding] = hit
        # Actions: rotation, then translation unless Wait (which freezes for wait_ticks).
        n = len(ev.decided)  # (map over the dict's own get: 1.5x a generator's calls)
        act = np.fromiter(map(actions.get, ev.decided, itertools.repeat(_NO_ACTION, n)), np.int64, n)
        known = act
        if len(act) and act.view(np.uint64).max() >= N_ACTIONS:  # (a negative one too, seen unsigned)
            none = act == _NO_ACTION
            if none.any():
                ev.missing = [aid for aid, m in zip(ev.decided, none.tolist()) if m]
            known = np.where((act < 0) | (act >= N_ACTIONS), KEEP_GOING, act)  # missing or unknown: keep going
        turn = _TURN_STEPS[known]  # each action's turn in steps, by table
        wait = (act == WAIT) if cfg.wait_enabled else np.zeros(len(deciding), dtype=bool)
        self.turns[deciding] = (self.turns[deciding] + turn) % self.directions
        frozen = self.frozen
        moving = frozen == 0  # (frozen counts down to 0, never below)
        waiting = deciding[wait]
        moving[waiting] = False
        frozen -= frozen > 0
        frozen[waiting] = cfg.wait_ticks - 1
        mv = moving.nonzero()[0]
        h = self.turns[mv]
        move = np.empty((len(mv), 2))
        np.take(self._cos, h, out=move[:, 0])  # V's direction: correctly rounded constants
        np.take(self._sin, h, out=move[:, 1])
        move *= cfg.speed
        self.pos[mv] += move
        ev.moved = [self.ids[k] for k in mv.tolist()]
        lo, hi = self.pos.min(axis=0, initial=0.0), self.pos.max(axis=0, initial=0.0)
        if lo[0] < 0 or lo[1] < 0 or hi[0] >= self.width or hi[1] >= self.height:
            out = ((self.pos[:, 0] < 0) | (self.pos[:, 0] >= self.width)
                   | (self.pos[:, 1] < 0) | (self.pos[:, 1] >= self.height))
            ks = np.nonzero(out)[0]
            self.pos[ks] = self.start_pos[ks]
            if cfg.respawn_heading == "start":
                self.turns[ks] = self.start_turns[ks]
            self.respawned[ks] = True
            self.colliding[ks] = False
            ev.left = [self.ids[k] for k in ks.tolist()]
        self.tick += 1
        return ev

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
        return {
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

    def _colours(self) -> list[str]:
        """Each agent's colour, in slot order (kept while the agents stay the same)."""
        cached = getattr(self, "_colour_cache", None)
        if cached is None or cached[0] != self.ids:
            cached = self._colour_cache = (list(self.ids), [colour_of(a) for a in self.ids])
        return list(cached[1])

    _STATE_ARRAYS = (("obs_xy", float), ("obs_r", float), ("obs_id", np.int64), ("obs_border", bool),
                     ("pos", float), ("turns", np.int64), ("start_pos", float), ("start_turns", np.int64),
                     ("frozen", np.int64), ("colliding", bool), ("respawned", bool))

    def to_state(self, lists: bool = True) -> dict:
        """The world's whole state as plain lists (floats exact), for a checkpoint: obstacles,
        agents' poses, starts and Wait counters, the tick, the size.
        ``lists=False``: numpy copies instead (quick, for the world's checkpoint thread to
        pack with ``state_packed``)."""
        st = {"tick": self.tick, "width": self.width, "height": self.height,
              "next_obstacle_id": self._next_obstacle_id, "ids": list(self.ids),
              "departed": [[aid, p.tolist(), th] for aid, (p, th) in sorted(self._departed.items())]}
        for name, _ in self._STATE_ARRAYS:
            st[name] = getattr(self, name).copy()
        return state_lists(st) if lists else st

    @classmethod
    def from_state(cls, config: WorldConfig, st: dict) -> "World":
        """A world continuing from ``to_state``'s output; ConfigError if it does not fit."""
        w = cls(config, agent_ids=[])
        if "heading" in st and "turns" not in st:
            raise ConfigError("a world checkpoint of fleet before 0.3 (headings in radians, not turn steps): "
                              "start afresh (its runs do not replay on this version)")
        try:
            w.tick = int(st["tick"])
            w.width, w.height = float(st["width"]), float(st["height"])
            w._next_obstacle_id = int(st["next_obstacle_id"])
            w.ids = [int(a) for a in st["ids"]]
            for name, dtype in cls._STATE_ARRAYS:
                arr = _unpack(st[name], dtype)
                if name in ("obs_xy", "pos", "start_pos"):
                    arr = arr.reshape(-1, 2)
                setattr(w, name, arr)
            w._departed = {int(a): (np.array(p, dtype=float), int(th)) for a, p, th in st["departed"]}
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(f"not a world checkpoint: {e}") from None
        n, k = len(w.ids), len(w.obs_r)
        if any(len(getattr(w, a)) != n for a in ("pos", "turns", "start_pos", "start_turns", "frozen",
                                                 "colliding", "respawned")) or \
                any(len(getattr(w, a)) != k for a in ("obs_xy", "obs_id", "obs_border")) or w.tick < 0:
            raise ConfigError("not a world checkpoint: its arrays do not agree")
        side = 2 * config.agent_size
        if not all(math.isfinite(v) and side < v <= 100_000 for v in (w.width, w.height)):
            raise ConfigError(f"not a world checkpoint: a size of {w.width!r}x{w.height!r}")
        finite = all(np.isfinite(getattr(w, a)).all() for a in ("obs_xy", "obs_r", "pos", "start_pos"))
        lattice = all(((v >= 0) & (v < w.directions)).all() for v in (w.turns, w.start_turns)) and all(
            0 <= th < w.directions for _, th in w._departed.values())
        if not finite or not lattice or (k and not (w.obs_r > 0).all()) or (n and (w.frozen < 0).any()) \
                or len(set(w.ids)) != n or any(a < 0 for a in w.ids):
            raise ConfigError("not a world checkpoint: a position, radius, heading or id that cannot be")
        w._slot = {aid: i for i, aid in enumerate(w.ids)}
        w._sensed = None
        return w

    def digest_bytes(self) -> bytes:
        """Canonical bytes of the whole world state, for the run's digest."""
        h = hashlib.sha256()
        h.update(np.array([self.tick, self.width, self.height], dtype=np.float64).tobytes())
        for arr in (self.obs_xy, self.obs_r, self.obs_id, self.obs_border):
            h.update(np.ascontiguousarray(arr).tobytes())
        order = np.argsort(np.array(self.ids, dtype=np.int64), kind="stable")
        h.update(np.array(self.ids, dtype=np.int64)[order].tobytes())
        for arr in (self.pos, self.turns, self.start_pos, self.frozen, self.colliding):
            h.update(np.ascontiguousarray(arr[order]).tobytes())
        return h.digest()
