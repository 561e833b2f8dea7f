"""Where agents start: a free spot per agent, drawn from its own generator (seed, id) and tested
against the obstacles through a grid and a raster (``Spawner``, the world's collaborator: it reads
the layout it is given), and the bound on how many agents an area can hold (``room_for_agents``,
``check_room``).

Under ``contact = "block"`` (fleet.world.contact) the world also gives the spawner its solid
world, and no spot overlaps anything: a candidate counts only if a cart's disc there overlaps
no obstacle, wall capsule, border band or cart placed (the Contact's own test, ``Spawner.fits``);
a crowded world's fallback is the last candidate that overlaps nothing, else the first free
spot of a fixed scan (``SCAN_SPOTS``), else a ConfigError. Under "pass" every spot, and every
draw of the generator, is as it always was."""

from __future__ import annotations

import math

import numpy as np

from fleet.wire.errors import ConfigError
from fleet.world.contact import Contact
from fleet.world.sensing import ragged_ranges
from fleet.world.state import Layout

__all__ = [
    "ROOM_SAMPLES",
    "SCAN_CHUNK",
    "SCAN_SPOTS",
    "SPAWN_BATCH",
    "SPAWN_RASTER",
    "SPAWN_RASTER_CELLS",
    "SPAWN_TRIES",
    "STREAM_AGENT",
    "STREAM_OBSTACLES",
    "STREAM_ROOM",
    "AgentHash",
    "Spawner",
]

# Random streams, one per purpose, each derived from the root seed (SeedSequence([seed, s])).
STREAM_OBSTACLES = 1
STREAM_AGENT = 2
STREAM_ROOM = 3

#: Candidates tried for an agent's free spot, and how many are drawn and tested at once.
SPAWN_TRIES = 2000
SPAWN_BATCH = 250
#: The spawn raster's cells (Spawner._spawn_raster): at least this many px wide, at most about
#: this many cells.
SPAWN_RASTER, SPAWN_RASTER_CELLS = 4.0, 2_000_000
#: Points sampled to bound the room for agents (Spawner.room_for_agents).
ROOM_SAMPLES = 100_000
#: contact = "block"'s last resort (Spawner.scan_spot): a lattice of spots a quarter of a cart
#: apart (coarser if that would be more than about this many), tested this many at a time.
SCAN_SPOTS, SCAN_CHUNK = 1 << 20, 4096


class AgentHash:
    """The agents' positions in cells as wide as the distance a new spot must keep from them
    (``margin`` + ``half``, or ``reach`` if that is more: contact = "block"'s cart diameter), so
    that a candidate is tested against the few agents of its 3x3 cells, not all of them."""

    def __init__(self, pos: np.ndarray, half: float, margin: float, reach: float = 0.0) -> None:
        self.half, self.cell = half, max(margin + half, reach)
        self.cells: dict[tuple[int, int], list] = {}
        self._count, self._array = 0, None
        for p in pos:
            self.add(p)

    def __len__(self) -> int:
        """How many agents are hashed."""
        return self._count

    def add(self, p: np.ndarray) -> None:
        """Hash one more agent's position."""
        self.cells.setdefault((int(p[0] // self.cell), int(p[1] // self.cell)), []).append((p[0], p[1]))
        self._count += 1
        self._array = None

    def around(self, x: float, y: float) -> list:
        """The positions hashed in the 3x3 cells round (x, y)'s: every one closer than a cell."""
        cx, cy = int(x // self.cell), int(y // self.cell)
        return [q for i in (-1, 0, 1) for j in (-1, 0, 1) for q in self.cells.get((cx + i, cy + j), ())]

    def positions(self) -> np.ndarray:
        """Every position hashed, (n, 2), in no particular order (kept until the next ``add``)."""
        if self._array is None:
            self._array = np.array([q for v in self.cells.values() for q in v], dtype=float).reshape(-1, 2)
        return self._array

    def clear(self, x: float, y: float, margin: float) -> bool:
        """Whether every agent hashed is at least ``margin`` from (x, y) (to its disc)."""
        near = self.around(x, y)
        if not near:
            return True
        q = np.array(near)
        dx, dy = q[:, 0] - x, q[:, 1] - y
        return bool((np.sqrt(dx * dx + dy * dy) - self.half).min() >= margin)


def _made_for(layout: Layout, margin: float) -> tuple:
    """What a grid or raster over ``layout``'s obstacles, ``margin`` apart, is kept for: the
    obstacle arrays (the world makes new ones when they change), the size and the margin."""
    return (layout.obs_xy, layout.obs_r, layout.width, layout.height, margin)


def _same(made_for: tuple | None, layout: Layout, margin: float) -> bool:
    """Whether ``made_for`` (``_made_for``'s) is ``layout``'s and ``margin``'s."""
    return (
        made_for is not None
        and made_for[0] is layout.obs_xy
        and made_for[1] is layout.obs_r
        and made_for[2:] == (layout.width, layout.height, margin)
    )


class Spawner:
    """Free spots for a world's agents (``World.spawner``), in the layout it is given (the
    obstacles and the area: ``Layout``), and the room an area has for them. Its own state is
    what it keeps between spots: the obstacles' grid and raster while the layout stays, the
    walls' array."""

    def __init__(self, config) -> None:
        #: the world's config (its seed, collision distance, agent size, depot and walls)
        self.config = config
        # the obstacles' grid, and the layout and margin it was made for (obstacle arrays, size, margin)
        self._index_for, self._index = None, None
        # the raster, None until built, what it is for, and the candidates tested meanwhile
        self._raster_for, self._raster, self._tested = None, None, 0
        self._walls = None  # (the config's walls as one array: they never change)
        # contact = "block"'s scan: the Contact it was made for and its spots, in scan order
        self._scan_for, self._scan = None, None

    # -------------------------------------------------------------------- agents
    def agent_rng(self, agent_id: int, salt: int = 0) -> np.random.Generator:
        """Agent ``agent_id``'s own generator of spots and headings (seed, id and ``salt``)."""
        return np.random.default_rng(np.random.SeedSequence([self.config.seed, STREAM_AGENT, agent_id, salt]))

    def free_spot(
        self,
        rng: np.random.Generator,
        near: AgentHash,
        layout: Layout,
        tries: int = SPAWN_TRIES,
        solid: Contact | None = None,
    ) -> np.ndarray:
        """A random point at least twice the collision distance from every obstacle's disc and
        every agent (``near`` holds their positions); after ``tries`` candidates, the last one
        (crowded: the learner will have to cope). With a depot (a scenario's) the candidates lie
        in the square round it (``WorldConfig.depot_reach``), and where walls stand only those
        whose line from the depot's centre crosses none count, the crowded last one too.

        ``solid``, contact = "block"'s solid world (``World.contact``): a candidate counts only
        if a cart there overlaps nothing (``fits``), the crowded last one too; if none of the
        ``tries`` does, the first free spot of the scan (``scan_spot``), else ConfigError. The
        candidates drawn are the same, so a spot that overlaps nothing is the one "pass" gives.

        Candidates are drawn and tested against the obstacles in batches, through the obstacle
        grid; the generator is left exactly where drawing them one by one would leave it, so the
        spots (and every run's digest) do not depend on the batching."""
        width, height = layout.width, layout.height
        margin = 2 * self.config.collision_distance
        lo = min(margin, width / 4), min(margin, height / 4)
        sx, sy = (width - lo[0]) - lo[0], (height - lo[1]) - lo[1]
        if self.config.depot:  # a scenario's depot: the square round it (clipped to the world)
            x, y, _ = self.config.depot
            reach = self.config.depot_reach()
            hi = min(width - lo[0], x + reach), min(height - lo[1], y + reach)
            lo = max(lo[0], x - reach), max(lo[1], y - reach)
            sx, sy = hi[0] - lo[0], hi[1] - lo[1]
        p = np.array([width / 2, height / 2])
        if self.config.depot:
            p = np.array(self.config.depot[:2])
        walled = bool(self.config.depot and self.config.walls)
        drawn = 0
        batches = []  # (contact = "block": each batch's candidates and which are clear of the static world)
        while drawn < tries:
            b = min(SPAWN_BATCH, tries - drawn)
            state = rng.bit_generator.state
            u = rng.random(2 * b)
            xs, ys = lo[0] + sx * u[0::2], lo[1] + sy * u[1::2]
            ok = self.clear_of_obstacles(xs, ys, margin, layout)
            seen = self._seen_from_depot(xs, ys) if walled else None
            if walled:
                ok &= seen
            if solid is not None:  # no obstacle, wall or border band where a cart's disc would be
                fits = solid.clear(np.column_stack([xs, ys]), solid.r)
                if walled:
                    fits &= seen
                ok &= fits
                batches.append((xs, ys, fits))
            for j in np.flatnonzero(ok).tolist():
                if near.clear(xs[j], ys[j], margin) and (
                    solid is None or self.fits(solid, near, xs[j], ys[j], static=False)
                ):
                    rng.bit_generator.state = state
                    rng.random(2 * (j + 1))  # as if the candidates had been drawn one by one
                    return np.array([xs[j], ys[j]])
            drawn += b
            if solid is not None:
                continue
            last = len(xs) - 1 if not walled else (int(np.flatnonzero(seen)[-1]) if seen.any() else None)
            if last is not None:  # (crowded: the last candidate, one the depot sees where walls stand)
                p = np.array([xs[last], ys[last]])
        if solid is None:
            return p
        placed = near.positions()
        for xs, ys, fits in reversed(batches):  # (crowded: the last candidate that overlaps nothing)
            idx = np.flatnonzero(fits)
            if len(idx):
                apart = solid.clear(np.column_stack([xs[idx], ys[idx]]), solid.r, p=placed, static=False)
                if apart.any():
                    j = int(idx[np.flatnonzero(apart)[-1]])
                    return np.array([xs[j], ys[j]])
        return self.scan_spot(solid, near, layout)

    @staticmethod
    def fits(solid: Contact, near: AgentHash, x: float, y: float, static: bool = True) -> bool:
        """Whether a cart at (x, y) overlaps no cart of ``near`` and (``static``) no obstacle,
        wall or border band of ``solid`` (contact = "block"'s test: ``Contact.clear``)."""
        others = near.around(x, y) if near.cell >= 2 * solid.r else near.positions()
        return bool(solid.clear(np.array([[x, y]]), solid.r, p=np.array(others, float), static=static)[0])

    def scan_spot(self, solid: Contact, near: AgentHash, layout: Layout) -> np.ndarray:
        """contact = "block"'s last resort: the first spot of a fixed lattice (``SCAN_SPOTS``),
        nearest first to the depot's centre (else the world's), where a cart overlaps nothing
        (and, where walls stand round a depot, that the depot sees); ConfigError (one line: how
        many carts fit) if there is none. Deterministic: no generator is drawn."""
        spots = self._scan_spots(solid, layout)
        placed = near.positions()
        for i in range(0, len(spots), SCAN_CHUNK):
            chunk = spots[i : i + SCAN_CHUNK]
            apart = solid.clear(chunk, solid.r, p=placed, static=False)
            if apart.any():
                return chunk[int(np.argmax(apart))].copy()
        raise ConfigError(
            f"no room for another cart under contact = block: {len(near)} fit in the "
            f"{layout.width:g}x{layout.height:g} px world (no spot left clear of the obstacles, walls, "
            "border and other carts); give a larger --size, fewer --agents or fewer --obstacles"
        )

    def _scan_spots(self, solid: Contact, layout: Layout) -> np.ndarray:
        """``scan_spot``'s lattice: its spots clear of the static world, nearest the centre first
        (made once for each Contact: the world makes a new one when its layout changes)."""
        if self._scan_for is solid:
            return self._scan
        width, height = layout.width, layout.height
        g = max(solid.r / 2, math.sqrt(width * height / SCAN_SPOTS))
        xs = (np.arange(int(width // g) + 1) + 0.5) * g
        ys = (np.arange(int(height // g) + 1) + 0.5) * g
        pts = np.column_stack([np.repeat(xs, len(ys)), np.tile(ys, len(xs))])
        keep = np.empty(len(pts), dtype=bool)
        walled = bool(self.config.depot and self.config.walls)
        step = max(1, (1 << 22) // max(1, len(self.config.walls)))  # (bounded memory: walls x spots)
        for i in range(0, len(pts), step):
            part = pts[i : i + step]
            keep[i : i + step] = solid.clear(part, solid.r)
            if walled:
                keep[i : i + step] &= self._seen_from_depot(part[:, 0], part[:, 1])
        pts = pts[keep]
        hx, hy = self.config.depot[:2] if self.config.depot else (width / 2, height / 2)
        dx, dy = pts[:, 0] - hx, pts[:, 1] - hy
        self._scan_for, self._scan = solid, pts[np.argsort(dx * dx + dy * dy, kind="stable")]
        return self._scan

    def _seen_from_depot(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Whether the straight line from the depot's centre to each (x, y) crosses no wall (a
        spot inside a closed room of walls is no start: the cart could never leave it)."""
        x0, y0, _ = self.config.depot
        w = self._walls
        if w is None:  # (the config's walls never change: one array for every batch of candidates)
            w = self._walls = np.array(self.config.walls, dtype=float).reshape(-1, 4)
        ax, ay, bx, by = w[:, 0:1], w[:, 1:2], w[:, 2:3], w[:, 3:4]  # (walls, 1) against (candidates,)

        def side(px, py, qx, qy, rx, ry):  # the sign of the cross product (q - p) x (r - p)
            return np.sign((qx - px) * (ry - py) - (qy - py) * (rx - px))

        d1, d2 = side(ax, ay, bx, by, x0, y0), side(ax, ay, bx, by, xs, ys)
        d3, d4 = side(x0, y0, xs, ys, ax, ay), side(x0, y0, xs, ys, bx, by)
        crosses = (d1 * d2 <= 0) & (d3 * d4 <= 0)
        return ~crosses.any(axis=0)

    def _spawn_index(self, margin: float, layout: Layout) -> tuple:
        """A grid over the obstacles with cells ``margin`` + the largest radius wide, and each
        cell's 3x3 neighbourhood as ragged lists: every obstacle that can be within ``margin`` of
        a point lies in the neighbourhood of the point's cell (rebuilt when the obstacles change)."""
        if _same(self._index_for, layout, margin):
            return self._index
        obs_xy, obs_r, width, height = layout
        cell = margin + float(obs_r.max())
        gx, gy = int(width // cell) + 1, int(height // cell) + 1
        cx = np.clip((obs_xy[:, 0] // cell).astype(np.int64), 0, gx - 1)
        cy = np.clip((obs_xy[:, 1] // cell).astype(np.int64), 0, gy - 1)
        offs = np.array([-1, 0, 1])
        tx = (cx[:, None, None] + offs[None, :, None]).repeat(3, axis=2)
        ty = (cy[:, None, None] + offs[None, None, :]).repeat(3, axis=1)
        ok = (tx >= 0) & (tx < gx) & (ty >= 0) & (ty < gy)
        target = (tx * gy + ty)[ok]
        member = np.broadcast_to(np.arange(len(obs_r))[:, None, None], ok.shape)[ok]
        order = np.lexsort((member, target))
        count = np.bincount(target, minlength=gx * gy)
        self._index_for = _made_for(layout, margin)
        self._index = (cell, gx, gy, np.concatenate([[0], np.cumsum(count)[:-1]]), count, member[order])
        return self._index

    def clearance(self, xs: np.ndarray, ys: np.ndarray, margin: float, layout: Layout) -> np.ndarray:
        """Each point's distance to the nearest obstacle's disc of ``layout``, among those of its
        spawn-grid neighbourhood (inf when none is there: then every disc is more than ``margin``
        away)."""
        n = len(xs)
        out = np.full(n, np.inf)
        if not len(layout.obs_r) or not n:
            return out
        cell, gx, gy, start, count, flat = self._spawn_index(margin, layout)
        c = np.clip((xs // cell).astype(np.int64), 0, gx - 1) * gy + np.clip(
            (ys // cell).astype(np.int64), 0, gy - 1
        )
        cnt = count[c]
        row, pos = ragged_ranges(start[c], cnt)
        if len(pos):
            k = flat[pos]
            dx, dy = layout.obs_xy[k, 0] - xs[row], layout.obs_xy[k, 1] - ys[row]
            d = np.sqrt(dx * dx + dy * dy) - layout.obs_r[k]
            nz = np.flatnonzero(cnt)
            out[nz] = np.minimum.reduceat(d, (np.cumsum(cnt) - cnt)[nz])
        return out

    def spawn_raster(self, margin: float, candidates: int, layout: Layout):
        """Cells of ``SPAWN_RASTER`` px or more over the world, each marked if every point in it
        is closer than ``margin`` to an obstacle's disc (its centre is closer than margin less
        half its diagonal, the distance being 1-Lipschitz): candidates falling there need no
        exact test. Built once enough candidates were tested for it to pay (None until then;
        ``candidates``: how many are about to be)."""
        if not _same(self._raster_for, layout, margin):
            self._raster_for, self._raster, self._tested = _made_for(layout, margin), None, 0
        if self._raster is None:
            width, height = layout.width, layout.height
            g = max(SPAWN_RASTER, math.sqrt(width * height / SPAWN_RASTER_CELLS))
            nx, ny = int(math.ceil(width / g)), int(math.ceil(height / g))
            self._tested += candidates
            if self._tested < nx * ny // 4:
                return None
            cx = (np.arange(nx) + 0.5) * g
            blocked = np.empty((nx, ny), dtype=bool)
            cy = (np.arange(ny) + 0.5) * g
            rows = max(1, 1_000_000 // ny)
            for i in range(0, nx, rows):  # in slabs: bounded memory
                xs = np.repeat(cx[i : i + rows], ny)
                ys = np.tile(cy, len(cx[i : i + rows]))
                blocked[i : i + rows] = (
                    self.clearance(xs, ys, margin, layout) < margin - 0.7072 * g
                ).reshape(-1, ny)
            self._raster = (g, nx, ny, blocked)
        return self._raster

    def clear_of_obstacles(self, xs: np.ndarray, ys: np.ndarray, margin: float, layout: Layout) -> np.ndarray:
        """For each candidate, whether every obstacle's disc of ``layout`` is at least ``margin``
        away (exactly: the raster only skips candidates that are surely too close)."""
        n = len(xs)
        if not len(layout.obs_r):
            return np.ones(n, dtype=bool)
        raster = self.spawn_raster(margin, n, layout)
        if raster is None:
            return self.clearance(xs, ys, margin, layout) >= margin
        g, nx, ny, blocked = raster
        ok = ~blocked[
            np.clip((xs // g).astype(np.int64), 0, nx - 1), np.clip((ys // g).astype(np.int64), 0, ny - 1)
        ]
        idx = np.flatnonzero(ok)
        if len(idx):
            ok[idx] = self.clearance(xs[idx], ys[idx], margin, layout) >= margin
        return ok

    def room_for_agents(self, layout: Layout, obstacles: bool = True, samples: int = ROOM_SAMPLES) -> int:
        """An upper bound on how many agents can each get a free spot (``free_spot``): among
        the obstacles of ``layout``, or (``obstacles=False``) in its area alone.

        A free spot keeps ``2 collision_distance`` (m) from every obstacle's disc and from the
        sides, and an agent's centre keeps ``s = m + agent_size / 2`` from the others'. So discs
        of radius s/2 around the spots are disjoint, and each lies in the region D of points
        within s/2 of a free spot: inside the sides' margin less s/2 and, with ``obstacles``, at
        least ``m - s/2`` from every obstacle's disc. Hence n pi (s/2)^2 <= area(D); D's area is
        estimated from ``samples`` points (a generator of its own) and taken at the upper end of
        a 4-sigma interval. Above the bound, free spots cannot exist for every agent; below it
        they may (random placement fills about 55-60% of a packing)."""
        c = self.config
        width, height = layout.width, layout.height
        m = 2 * c.collision_distance
        half_s = (m + c.agent_size / 2) / 2
        lo = min(m, width / 4), min(m, height / 4)
        x0, y0 = max(0.0, lo[0] - half_s), max(0.0, lo[1] - half_s)
        x1, y1 = min(width, width - lo[0] + half_s), min(height, height - lo[1] + half_s)
        box = (x1 - x0) * (y1 - y0)
        clearance = m - half_s
        f = 1.0
        if obstacles and len(layout.obs_r) and clearance + float(layout.obs_r.max()) > 0:
            rng = np.random.default_rng(np.random.SeedSequence([c.seed, STREAM_ROOM]))
            u = rng.random((samples, 2))
            xs, ys = x0 + (x1 - x0) * u[:, 0], y0 + (y1 - y0) * u[:, 1]
            free = self.clearance(xs, ys, clearance, layout) >= clearance
            f = np.count_nonzero(free) / samples
            f = min(1.0, f + 4 * math.sqrt(f * (1 - f) / samples) + 1 / samples)
        return int(box * f / (math.pi * half_s * half_s))

    def check_room(self, n_agents: int, layout: Layout) -> None:
        """ConfigError (one line) if ``n_agents`` cannot each get a spot clear of the others in
        the area of ``layout``, whatever the obstacles (``room_for_agents(obstacles=False)``).
        Between that and the room the obstacles leave, the world is crowded: agents that find no
        free spot start at their last candidate (``free_spot``), closer to obstacles (under
        contact = "block", the last that overlaps nothing)."""
        if n_agents <= 0:
            return
        most = self.room_for_agents(layout, obstacles=False)
        if n_agents > most:
            c = self.config
            m = 2 * c.collision_distance
            width, height = layout.width, layout.height
            raise ConfigError(
                f"{n_agents} agents cannot each get a spot {m + c.agent_size / 2:g} px from the others in "
                f"{width:g}x{height:g} px: at most {most} fit "
                f"({most / (width * height) * 1e6:.0f} "
                f"per million px^2); give a larger --size or fewer --agents"
            )
