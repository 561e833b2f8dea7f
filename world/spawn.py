"""Where agents start: a free spot per agent, drawn from its own generator (seed, id) and tested
against the obstacles through a grid and a raster (``Spawner``, mixed into ``World``), and the
bound on how many agents an area can hold (``room_for_agents``, ``check_room``)."""

from __future__ import annotations

import math

import numpy as np

from fleet.wire.errors import CommandError, ConfigError, Stopped
from fleet.world.sensing import ragged_ranges
from fleet.world.state import AGENT_ARRAYS

# Random streams, one per purpose, each derived from the root seed (SeedSequence([seed, s])).
_STREAM_OBSTACLES = 1
_STREAM_AGENT = 2
_STREAM_ROOM = 3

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


class Spawner:
    """Placing agents at free spots (``World`` mixes this in)."""

    # -------------------------------------------------------------------- agents
    def _agent_rng(self, agent_id: int, salt: int = 0) -> np.random.Generator:
        return np.random.default_rng(
            np.random.SeedSequence([self.config.seed, _STREAM_AGENT, agent_id, salt])
        )

    def _inside(self, p: np.ndarray) -> bool:
        return bool(0 <= p[0] < self.width and 0 <= p[1] < self.height)

    def _free_spot(
        self, rng: np.random.Generator, near: "_AgentHash", tries: int = SPAWN_TRIES
    ) -> np.ndarray:
        """A random point at least twice the collision distance from every obstacle's disc and
        every agent (``near`` holds their positions); after ``tries`` candidates, the last one
        (crowded: the learner will have to cope). With a depot (a scenario's) the candidates lie
        in the square round it (``WorldConfig.depot_reach``), and where walls stand only those
        whose line from the depot's centre crosses none count, the crowded last one too.

        Candidates are drawn and tested against the obstacles in batches, through the obstacle
        grid; the generator is left exactly where drawing them one by one would leave it, so the
        spots (and every run's digest) do not depend on the batching."""
        margin = 2 * self.config.collision_distance
        lo = min(margin, self.width / 4), min(margin, self.height / 4)
        sx, sy = (self.width - lo[0]) - lo[0], (self.height - lo[1]) - lo[1]
        if self.config.depot:  # a scenario's depot: the square round it (clipped to the world)
            x, y, _ = self.config.depot
            reach = self.config.depot_reach()
            hi = min(self.width - lo[0], x + reach), min(self.height - lo[1], y + reach)
            lo = max(lo[0], x - reach), max(lo[1], y - reach)
            sx, sy = hi[0] - lo[0], hi[1] - lo[1]
        p = np.array([self.width / 2, self.height / 2])
        if self.config.depot:
            p = np.array(self.config.depot[:2])
        walled = bool(self.config.depot and self.config.walls)
        drawn = 0
        while drawn < tries:
            b = min(SPAWN_BATCH, tries - drawn)
            state = rng.bit_generator.state
            u = rng.random(2 * b)
            xs, ys = lo[0] + sx * u[0::2], lo[1] + sy * u[1::2]
            ok = self._clear_of_obstacles(xs, ys, margin)
            seen = self._seen_from_depot(xs, ys) if walled else None
            if walled:
                ok &= seen
            for j in np.flatnonzero(ok).tolist():
                if near.clear(xs[j], ys[j], margin):
                    rng.bit_generator.state = state
                    rng.random(2 * (j + 1))  # as if the candidates had been drawn one by one
                    return np.array([xs[j], ys[j]])
            drawn += b
            last = len(xs) - 1 if not walled else (int(np.flatnonzero(seen)[-1]) if seen.any() else None)
            if last is not None:  # (crowded: the last candidate, one the depot sees where walls stand)
                p = np.array([xs[last], ys[last]])
        return p

    def _seen_from_depot(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Whether the straight line from the depot's centre to each (x, y) crosses no wall (a
        spot inside a closed room of walls is no start: the cart could never leave it)."""
        x0, y0, _ = self.config.depot
        w = getattr(self, "_wall_array", None)
        if w is None:  # (the config's walls never change: one array for every batch of candidates)
            w = self._wall_array = np.array(self.config.walls, dtype=float).reshape(-1, 4)
        ax, ay, bx, by = w[:, 0:1], w[:, 1:2], w[:, 2:3], w[:, 3:4]  # (walls, 1) against (candidates,)

        def side(px, py, qx, qy, rx, ry):  # the sign of the cross product (q - p) x (r - p)
            return np.sign((qx - px) * (ry - py) - (qy - py) * (rx - px))

        d1, d2 = side(ax, ay, bx, by, x0, y0), side(ax, ay, bx, by, xs, ys)
        d3, d4 = side(x0, y0, xs, ys, ax, ay), side(x0, y0, xs, ys, bx, by)
        crosses = (d1 * d2 <= 0) & (d3 * d4 <= 0)
        return ~crosses.any(axis=0)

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
        c = np.clip((xs // cell).astype(np.int64), 0, gx - 1) * gy + np.clip(
            (ys // cell).astype(np.int64), 0, gy - 1
        )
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
            for i in range(0, nx, rows):  # in slabs: bounded memory
                xs = np.repeat(cx[i : i + rows], ny)
                ys = np.tile(cy, len(cx[i : i + rows]))
                blocked[i : i + rows] = (self._clearance(xs, ys, margin) < margin - 0.7072 * g).reshape(
                    -1, ny
                )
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
        ok = ~blocked[
            np.clip((xs // g).astype(np.int64), 0, nx - 1), np.clip((ys // g).astype(np.int64), 0, ny - 1)
        ]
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
                f"{self.width:g}x{self.height:g} px: at most {most} fit "
                f"({most / (self.width * self.height) * 1e6:.0f} "
                f"per million px^2); give a larger --size or fewer --agents"
            )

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
            if self.cargo is not None:
                self.cargo.add_cart(aid)
        xy = np.array(spots).reshape(n, 2)
        turns = np.array(headings, dtype=np.int64)
        given = {"pos": xy, "start_pos": xy, "turns": turns, "start_turns": turns}  # the rest start at 0
        for name, dtype, cols, _ in AGENT_ARRAYS:
            new = given.get(name)
            if new is None:
                new = np.zeros((n, cols) if cols > 1 else n, dtype=dtype)
            setattr(self, name, np.concatenate([getattr(self, name), new]))
        self._sensed = None
