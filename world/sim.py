"""The world: its state and its step. Obstacles (random ones and a border of them), moving
square agents, and the tick's physics; its collaborators, in the modules beside it, are its
sensor (world/sensing.py's ``Sensor``: the scans, returned as a ``Scan``), its spawner (spawn.py's
``Spawner``: free spots and the room for agents) and its viewer output (snapshot.py's
``Snapshots``); checkpoints and the digest are state.py's, each over the arrays declared once in
state.AGENT_ARRAYS.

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
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from fleet.wire.actions import KEEP_GOING, N_ACTIONS, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.arith import D2R, turn_table
from fleet.wire.errors import CommandError, ConfigError, Stopped
from fleet.wire.scenario import Scenario, wall_points
from fleet.wire.world_config import MAX_OBSTACLES, WorldConfig
from fleet.world import state
from fleet.world.contact import Contact
from fleet.world.jams import Jams
from fleet.world.sensing import (
    AGENT_GRID_MIN,
    DENSE_PADDING,
    DENSE_SLACK,
    GRID_SPLIT,
    RowsOf,
    Scan,
    Sensing,
    Sensor,
)
from fleet.world.snapshot import Snapshots, colour_of
from fleet.world.spawn import ROOM_SAMPLES, SPAWN_BATCH, SPAWN_TRIES, STREAM_OBSTACLES, AgentHash, Spawner
from fleet.world.state import AGENT_ARRAYS, Layout, empty_agent_arrays, state_lists, state_packed

# (the world's face: the names its callers import from here, those of the modules beside it included)
__all__ = [
    "AGENT_ARRAYS",
    "AGENT_GRID_MIN",
    "DENSE_PADDING",
    "DENSE_SLACK",
    "GRID_SPLIT",
    "MAX_OBSTACLE_RADIUS",
    "ROOM_SAMPLES",
    "SPAWN_BATCH",
    "SPAWN_TRIES",
    "Layout",
    "Scan",
    "Sensing",
    "Sensor",
    "Snapshots",
    "Spawner",
    "TickEvents",
    "World",
    "colour_of",
    "empty_agent_arrays",
    "heading_vectors",
    "state_lists",
    "state_packed",
]

#: Each action's turn in steps, indexed by the action (World.step): left is anticlockwise.
_TURN_STEPS = np.zeros(N_ACTIONS, dtype=np.int64)
_TURN_STEPS[TURN_LEFT], _TURN_STEPS[TURN_RIGHT] = -1, 1
_TURN_STEPS.flags.writeable = False


@functools.lru_cache(maxsize=8)
def heading_vectors(directions: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of each heading k * 360 / directions, correctly rounded; read-only."""
    c, s = (np.array(v) for v in turn_table(directions))
    c.flags.writeable = s.flags.writeable = False
    return c, s


#: The action of an agent that decided and sent none (World.step): keeps going, counted missing.
_NO_ACTION = -(2**63)

#: Largest radius an obstacle added at run time may have, in pixels.
MAX_OBSTACLE_RADIUS = 500.0


@dataclass
class TickEvents:
    """The ground truth of one tick, for the monitor (identical for every approach)."""

    tick: int
    decided: list[int] = field(default_factory=list)  # agents that took a decision step
    collided: list[int] = field(default_factory=list)  # ...closer than collision_distance
    by_obstacle: list[int] = field(default_factory=list)  # ...of those, with a static obstacle that close
    entered: list[int] = field(default_factory=list)  # ...and were not at their last one
    left: list[int] = field(default_factory=list)  # left the environment, respawned
    moved: list[int] = field(default_factory=list)  # translated this tick
    step: float = 0.0  # pixels each moved agent travelled
    missing: list[int] = field(default_factory=list)  # decided but sent no action
    present: int = 0  # agents in the world during the tick
    bags: object = None  # a scenario's: what its bags did (TaskEvents)
    blocked: list[int] = field(default_factory=list)  # contact block: moved into something, stayed
    # (fleet.world.jams) carts with a task that have not moved for more than stuck_s
    stuck: list[int] = field(default_factory=list)
    deadlocks: int = 0  # deadlocks that first qualified this tick
    deadlocked: list[int] = field(default_factory=list)  # carts in a deadlock this tick

    @property
    def distance(self) -> float:
        return self.step * len(self.moved)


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
        #: contact = "block"'s solid world, made on first use (``contact``)
        self._contact = None
        #: stuck carts and deadlocks, tick by tick (fleet.world.jams: counters in ``still``, ``jammed``)
        self.jams = Jams(config.stuck_s, config.tick_rate)
        #: the id the next obstacle added gets (ids are never reused)
        self.next_obstacle_id = 0
        rng = np.random.default_rng(np.random.SeedSequence([config.seed, STREAM_OBSTACLES]))
        r = config.obstacle_radius
        xy = np.column_stack(
            [
                rng.uniform(r, self.width - r, config.n_obstacles),
                rng.uniform(r, self.height - r, config.n_obstacles),
            ]
        )
        self._append_obstacles(xy, np.full(config.n_obstacles, r), border=False)
        if config.border:
            self._build_border()
        if config.walls:  # a scenario's walls: obstacle discs like the border's (fleet.wire.scenario)
            pts = np.array(wall_points(config.walls, config.border_spacing), dtype=float).reshape(-1, 2)
            self._append_obstacles(pts, np.full(len(pts), r), border=True)
        # Agents, by slot; ids are the agents' names on the network.
        self.ids: list[int] = []
        self._slot: dict[int, int] = {}
        self.directions = config.directions  # headings: k turn steps, 0 <= k < directions
        self._cos, self._sin = heading_vectors(self.directions)
        #: each heading k in degrees, k * turn_deg (the same products as turns * turn_deg)
        self.turn_degrees = np.arange(self.directions) * float(config.turn_deg)
        for name, arr in empty_agent_arrays().items():  # (state.AGENT_ARRAYS: pos, turns, ...)
            setattr(self, name, arr)
        #: the world's sensor: the agents' scans (``Sensor.scan``: ``sense``, ``sense_all``, ``look``)
        self.sensor = Sensor(config, self.turn_degrees)
        #: the free spots of the agents placed (``Spawner.free_spot``) and the room for them
        self.spawner = Spawner(config)
        #: the viewers' output (``snapshot``)
        self.snapshots = Snapshots()
        # the last tick's sensing: its Sensing, the deciding agents' slots and their nearest objects
        self._sensed: Sensing | None = None
        self._deciding: np.ndarray = np.zeros(0, dtype=np.int64)
        self._nearest: np.ndarray = np.zeros(0)
        #: start poses of agents that left, {id: (position, heading in turn steps)}: a returning one's
        self.departed: dict[int, tuple[np.ndarray, int]] = {}
        ids = range(config.n_agents) if agent_ids is None else agent_ids
        self.check_room(len(ids))  # a density at which free spots cannot exist: refused before placing
        #: a scenario's bags and routes (fleet.baggage.cargo), or None
        self.cargo = None
        if config.scenario:
            from fleet.baggage.cargo import Cargo  # lazy: only a scenario's world has bags

            scenario = Scenario.from_json(config.scenario, "world config: scenario")
            if scenario.stations:
                self.cargo = Cargo(scenario, config.tick_rate, config.seed, allocation=config.allocation)
        self._place(ids, stop)

    # ----------------------------------------------------------------- obstacles
    def _append_obstacles(self, xy: np.ndarray, r: np.ndarray, border: bool) -> np.ndarray:
        n = len(xy)
        ids = np.arange(self.next_obstacle_id, self.next_obstacle_id + n, dtype=np.int64)
        self.next_obstacle_id += n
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
        pts = np.concatenate(
            [
                np.column_stack([xs, np.zeros_like(xs)]),
                np.column_stack([xs, np.full_like(xs, self.height)]),
                np.column_stack([np.zeros_like(ys), ys]),
                np.column_stack([np.full_like(ys, self.width), ys]),
            ]
        )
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

    @property
    def layout(self) -> Layout:
        """The obstacles and the area, as the sensor and the spawner read them."""
        # (tuple.__new__: Layout(...) without a namedtuple's Python-level __new__, every tick)
        return tuple.__new__(Layout, (self.obs_xy, self.obs_r, self.width, self.height))

    def add_obstacle(self, x: float, y: float, radius: float | None = None) -> int:
        """Add a disc obstacle at (x, y) (inside the environment); returns its id."""
        r = self.config.obstacle_radius if radius is None else radius
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (x, y, r)):
            raise CommandError(
                f"obstacle position and radius must be finite numbers, got ({x!r}, {y!r}, r={r!r})"
            )
        if not (0 <= x <= self.width and 0 <= y <= self.height):
            raise CommandError(
                f"obstacle at ({x:g}, {y:g}) is outside the {self.width:g}x{self.height:g} environment"
            )
        if not (0 < r <= MAX_OBSTACLE_RADIUS):
            raise CommandError(f"obstacle radius must be in (0, {MAX_OBSTACLE_RADIUS:g}], got {r:g}")
        if self.n_obstacles >= MAX_OBSTACLES:
            raise CommandError(f"no more obstacles: {self.n_obstacles:,} in all (at most {MAX_OBSTACLES:,})")
        if self.config.contact == "block" and len(self.ids):  # nothing is placed in overlap
            hit = self.contact().carts_overlapping((x, y), (x, y), r, self.pos)
            if len(hit):
                k = min(hit.tolist(), key=self.ids.__getitem__)  # (the lowest id of those it would overlap)
                more = f" (and {len(hit) - 1} more)" if len(hit) > 1 else ""
                raise CommandError(
                    f"obstacle at ({x:g}, {y:g}) r={r:g} would overlap cart {self.ids[k]} at "
                    f"({self.pos[k, 0]:.1f}, {self.pos[k, 1]:.1f}){more}: refused (contact = block)"
                )
        return int(self._append_obstacles(np.array([[x, y]]), np.array([r]), border=False)[0])

    def remove_obstacle(
        self,
        obstacle_id: int | None = None,
        x: float | None = None,
        y: float | None = None,
        within: float = 30.0,
    ) -> int:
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
        Under contact = "block" so is a cart the new border band (or anything) would overlap,
        to a spot where it overlaps nothing (``Spawner.free_spot``); if there is none, the
        resize is refused and nothing changes.
        """
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (width, height)):
            raise CommandError(f"size must be finite numbers, got {width!r}x{height!r}")
        probe = self.config  # reuse the config's bounds check
        try:
            probe.replace(width=float(width), height=float(height))
        except Exception as e:  # ConfigError: re-raise as a refused command
            raise CommandError(f"resize refused: {e}") from None
        block = self.config.contact == "block"
        if block:  # (what a refused resize puts back)
            obstacles = [name for name, _ in state.OBSTACLE_ARRAYS]
            kept = {a: getattr(self, a) for a in ("width", "height", "next_obstacle_id", *obstacles)}
            kept["pos"], kept["start_pos"] = self.pos.copy(), self.start_pos.copy()
        self.width, self.height = float(width), float(height)
        inside = (
            (self.obs_xy[:, 0] >= 0)
            & (self.obs_xy[:, 0] <= self.width)
            & (self.obs_xy[:, 1] >= 0)
            & (self.obs_xy[:, 1] <= self.height)
        )
        removed = int(np.sum(~inside & ~self.obs_border))  # portable: integers
        self._keep_obstacles(inside & ~self.obs_border)
        if self.config.border:
            self._build_border()
        moved = []
        solid = self.contact() if block else None
        # the carts to move: outside (or their starts), or, under block, overlapping the new border
        move = np.array(
            [not (self._inside(p) and self._inside(q)) for p, q in zip(self.pos, self.start_pos)], dtype=bool
        )
        if block:
            move |= solid.static_overlaps(self.pos)
            settled = ~move  # (the carts that stay, then those moved)
        for aid in self.ids:
            k = self._slot[aid]
            if not move[k]:
                continue
            if block:  # (among the carts that stay and those moved already)
                near = self._agent_hash(self.pos[settled], solid)
            else:
                near = AgentHash(self.pos, self.config.agent_size / 2, 2 * self.config.collision_distance)
            rng = self.spawner.agent_rng(aid, salt=self.tick + 1)
            try:
                spot = self.spawner.free_spot(rng, near, self.layout, solid=solid)
            except ConfigError:  # (block only: no room left) nothing changes
                for a, v in kept.items():
                    setattr(self, a, v)
                raise CommandError(
                    f"resize to {float(width):g}x{float(height):g} refused: no spot left for cart {aid} "
                    f"where it overlaps nothing ({len(near)} carts placed, {len(self.ids)} in all; "
                    "contact = block)"
                ) from None
            self.pos[k] = self.start_pos[k] = spot
            moved.append(aid)
            if block:
                settled[k] = True
        return {"removed_obstacles": removed, "moved_agents": moved}

    def _inside(self, p: np.ndarray) -> bool:
        """Whether the point ``p`` lies in the environment."""
        return bool(0 <= p[0] < self.width and 0 <= p[1] < self.height)

    # -------------------------------------------------------------------- agents
    def room_for_agents(self, obstacles: bool = True, samples: int = ROOM_SAMPLES) -> int:
        """An upper bound on how many agents can each get a free spot: among this world's
        obstacles, or (``obstacles=False``) in its area alone (``Spawner.room_for_agents``)."""
        return self.spawner.room_for_agents(self.layout, obstacles, samples)

    def check_room(self, n_agents: int) -> None:
        """ConfigError (one line) if ``n_agents`` cannot each get a spot clear of the others in
        this area, whatever the obstacles (``Spawner.check_room``)."""
        self.spawner.check_room(n_agents, self.layout)

    def add_agent(self, agent_id: int) -> None:
        """Place a new agent at a free spot; the spot and heading follow from (seed, id)."""
        self._place([agent_id])

    def add_agents(self, agent_ids) -> None:
        """``add_agent`` for each, in order, in one pass (the same spots: a world starting with
        thousands of agents places them in linear time, not one array copy per agent)."""
        self._place(list(agent_ids))

    def _agent_hash(self, pos: np.ndarray, solid: Contact | None) -> AgentHash:
        """The agents at ``pos`` hashed for free spots (``Spawner.free_spot``); with ``solid``
        (contact = "block") in cells a cart's diameter wide at least."""
        reach = 2 * solid.r if solid is not None else 0.0
        return AgentHash(pos, self.config.agent_size / 2, 2 * self.config.collision_distance, reach)

    def _place(self, agent_ids, stop=None) -> None:
        """Add agents at free spots, in order; each one's spot and heading follow from (seed, id).
        ``stop`` (a threading.Event) set meanwhile: Stopped (placing 100,000 agents takes a while).
        Under contact = "block" no spot overlaps anything (``Spawner.free_spot``): a returning
        agent whose start pose is taken meanwhile gets a free spot of its own (and keeps its
        heading); ConfigError if there is no room, and no agent is added."""
        solid = self.contact() if self.config.contact == "block" else None
        near = self._agent_hash(self.pos, solid)
        layout = self.layout
        new_ids, spots, headings = [], [], []
        for agent_id in agent_ids:
            if stop is not None and len(new_ids) % 256 == 0 and stop.is_set():
                raise Stopped("stopped while placing the agents")
            if not isinstance(agent_id, int) or isinstance(agent_id, bool) or agent_id < 0:
                raise CommandError(f"agent id must be a non-negative integer, got {agent_id!r}")
            if agent_id in self._slot or agent_id in new_ids:
                raise CommandError(f"agent {agent_id} is already in the world")
            if agent_id in self.departed:  # a returning agent (a restart) keeps its start pose
                p, theta = self.departed[agent_id]
                p = p.copy()
                if solid is not None and not self.spawner.fits(solid, near, p[0], p[1]):
                    rng = self.spawner.agent_rng(agent_id, salt=self.tick + 1)
                    p = self.spawner.free_spot(rng, near, layout, solid=solid)
            else:
                rng = self.spawner.agent_rng(agent_id)
                p = self.spawner.free_spot(rng, near, layout, solid=solid)
                theta = int(rng.integers(self.directions))  # a heading of the lattice, uniformly
            near.add(p)
            new_ids.append(agent_id)
            spots.append(p)
            headings.append(theta)
        if not new_ids:
            return
        for aid in new_ids:  # (placed: the returning ones' start poses are theirs again)
            self.departed.pop(aid, None)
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

    def remove_agent(self, agent_id: int) -> None:
        """Take an agent out of the world (it left the fleet)."""
        if agent_id not in self._slot:
            raise CommandError(f"no agent {agent_id} in the world")
        k = self._slot.pop(agent_id)
        self.departed[agent_id] = (self.start_pos[k].copy(), int(self.start_turns[k]))
        self.ids.pop(k)
        keep = np.arange(len(self.turns)) != k
        for name, *_ in AGENT_ARRAYS:
            setattr(self, name, getattr(self, name)[keep])
        self._slot = {aid: i for i, aid in enumerate(self.ids)}
        self._sensed = None
        if self.cargo is not None:
            self.cargo.drop_cart(agent_id)  # (its bag goes back to its pickup: never lost)

    @property
    def heading(self) -> np.ndarray:
        """Each agent's heading in radians (k turn steps * turn_deg * D2R), for viewers and
        odometry; the world's own state is ``turns``."""
        return self.heading_deg * D2R

    @property
    def heading_deg(self) -> np.ndarray:
        """Each agent's heading in degrees, k turn steps * turn_deg."""
        return self.turns * float(self.config.turn_deg)

    # ------------------------------------------------------------------ sensing
    def sense(self) -> Sensing:
        """Scan, vectorised, for every agent that decides this tick (not in a Wait).

        Candidates are the obstacles of the agent's grid neighbourhood and the agents near it
        (all of them in a small fleet), as flat (agent, candidate) pairs; distances and
        bearings are computed on those pairs, so the cost grows with the agents, not with
        agents x objects. The scan lists obstacles first (ascending index), then agents.
        """
        deciding = np.nonzero(self.frozen == 0)[0]
        b_flat, d_flat, bounds, nearest, no, near = self.sensor.scan(
            deciding, self.pos, self.turns, self.layout
        )
        self._nearest = nearest  # the nearest object in range (inf: none), for collisions
        ids = [self.ids[k] for k in deciding.tolist()]
        respawned = self.respawned[deciding].tolist()
        self.respawned[deciding] = False
        self._deciding = deciding
        self._sensed = Sensing(self.tick, ids, b_flat, d_flat, bounds, respawned, no, near)
        self._bumps(self._sensed, deciding)
        if self.config.odometry or self.cargo is not None:  # (a cart knows where it is: it bids from there)
            self._sensed.poses = self.poses_of(deciding)
        if self.cargo is not None:
            self._sensed.goals = self.goals_of(deciding)
            self._sensed.tasks = self.cargo.tasks(ids)
        return self._sensed

    def goals_of(self, slots: np.ndarray) -> list:
        """[bearing, distance] of the next waypoint of the carts in ``slots`` (fleet.baggage.cargo)."""
        return self.cargo.readings(
            self.tick,
            [self.ids[k] for k in slots.tolist()],
            self.pos[slots],
            self.turns[slots] * float(self.config.turn_deg),
        )

    def poses_of(self, slots: np.ndarray) -> list:
        """[x, y, heading in radians] of the agents in ``slots``: their odometry."""
        return np.column_stack(
            (self.pos[slots], self.turns[slots] * float(self.config.turn_deg) * D2R)
        ).tolist()

    def sense_all(self) -> tuple[Sensing, Sensing]:
        """``sense()`` and ``look()`` of every agent in one scan: (the deciding agents' Sensing,
        exactly what ``sense()`` returns and with its effects, and every agent's, in slot order,
        waiting ones too). An agent's scan does not depend on who else is scanned, so the
        deciding part is cut from the whole."""
        n = len(self.ids)
        every = np.arange(n, dtype=np.int64)
        b_flat, d_flat, bounds, nearest, no, near = self.sensor.scan(every, self.pos, self.turns, self.layout)
        respawned_all = self.respawned.tolist()
        whole = Sensing(self.tick, list(self.ids), b_flat, d_flat, bounds, respawned_all, no, near)
        mask = self.frozen == 0
        deciding = np.nonzero(mask)[0]
        if len(deciding) == n:
            part = Sensing(self.tick, list(self.ids), b_flat, d_flat, bounds, respawned_all, no, near)
        else:  # (the deciders' entries cut from the whole only if someone reads them)
            part = RowsOf(
                whole,
                deciding,
                list(itertools.compress(self.ids, mask.tolist())),
                self.respawned[deciding].tolist(),
                no[mask],
            )
        self._nearest = nearest[mask]
        self.respawned[deciding] = False
        self._deciding = deciding
        self._sensed = part
        self._bumps(part, deciding)
        if self.config.odometry or self.cargo is not None:
            part.poses = self.poses_of(deciding)
        if self.cargo is not None:
            part.goals = self.goals_of(deciding)
            part.tasks = self.cargo.tasks(part.ids)
        return part, whole

    def _bumps(self, sensing: Sensing, deciding: np.ndarray) -> None:
        """Under ``contact = "block"``: each decider's bumper (``Sensing.bumps``), read and
        cleared."""
        if self.config.contact == "block":
            sensing.bumps = self.bumped[deciding].tolist()
            self.bumped[deciding] = False

    def look(self, slots: np.ndarray) -> Sensing:
        """The scans of the agents in ``slots`` (any of them, waiting or not), with no effect on
        the world: what their sensors would say now (viewers, environments' observations)."""
        slots = np.asarray(slots, dtype=np.int64)
        scan = self.sensor.scan(slots, self.pos, self.turns, self.layout)
        return Sensing(
            self.tick,
            [self.ids[k] for k in slots.tolist()],
            scan.flat_b,
            scan.flat_d,
            scan.bounds,
            self.respawned[slots].tolist(),
            scan.n_obstacles,
        )

    # ------------------------------------------------------------------ readers
    def snapshot(self) -> dict:
        """A plain-data view of the world for viewers (not for learners). The obstacles' part
        is built again only when they change (treat it as read-only)."""
        return self.snapshots.of(self)

    def to_state(self, lists: bool = True) -> dict:
        """The world's whole state as plain lists (floats exact), for a checkpoint: obstacles,
        agents' poses, starts and Wait counters, the tick, the size.
        ``lists=False``: numpy copies instead (quick, for the world's checkpoint thread to
        pack with ``state_packed``)."""
        return state.to_state(self, lists)

    @classmethod
    def from_state(cls, config: WorldConfig, st: dict) -> World:
        """A world continuing from ``to_state``'s output; ConfigError if it does not fit."""
        w = cls(config, agent_ids=[])
        state.restore(w, st)
        w._slot = {aid: i for i, aid in enumerate(w.ids)}
        return w

    def digest_bytes(self) -> bytes:
        """Canonical bytes of the whole world state, for the run's digest."""
        return state.digest_bytes(self)

    # ------------------------------------------------------------------ the step
    def _by_obstacle(self, rows: np.ndarray) -> list[int]:
        """The agents of the scan rows ``rows`` (each closer than the collision distance to
        something) that have a static obstacle (random, border, wall or added) that close: their
        collision steps are obstacle-caused; the others' are agent-caused (only agents that close).
        A scan lists its obstacles first (``Sensing.n_obstacles``): comparisons only."""
        close = self._sensed.obstacle_within(rows, self.config.collision_distance)
        return [self.ids[k] for k in self._deciding[rows][close].tolist()]

    def contact(self) -> Contact:
        """The solid world of ``contact = "block"`` (fleet.world.contact): the carts' discs, the
        obstacles placed at random or at run time as discs, the scenario's walls as capsules of
        the obstacles' radius (their discs are the sensor's), the border as a band of that
        radius. Made again when the obstacles or the area change."""
        key = (self.obs_xy, self.obs_r, self.width, self.height)
        made = self._contact
        if made is None or any(a is not b for a, b in zip(made[0][:2], key[:2])) or made[0][2:] != key[2:]:
            cfg = self.config
            free = ~self.obs_border
            walls = np.array(cfg.walls, dtype=np.float64).reshape(-1, 4)
            made = self._contact = (
                key,
                Contact(
                    cfg.agent_size / 2,
                    self.width,
                    self.height,
                    self.obs_xy[free],
                    self.obs_r[free],
                    walls[:, :2],
                    walls[:, 2:],
                    cfg.obstacle_radius,
                    border=cfg.obstacle_radius if cfg.border else None,
                ),
            )
        return made[1]

    def _settle(self, mv: np.ndarray, move: np.ndarray, moving: np.ndarray, ev: TickEvents) -> tuple:
        """``contact = "block"``: the moves of the slots ``mv`` that stand (fleet.world.contact's
        resolution, all carts at once); the others' carts stay (``moving`` cleared, listed in
        ``ev.blocked``). Returns those moves and the blocked pairs (src, dst: slots)."""
        p = self.pos
        e = p.copy()
        e[mv] += move
        got = self.contact().resolve(p, e)
        stands = got.stands[mv]
        if stands.all():
            return mv, move, got.src, got.dst
        stopped = mv[~stands]
        moving[stopped] = False
        self.bumped[stopped] = True
        ev.blocked = [self.ids[k] for k in stopped.tolist()]
        return mv[stands], move[stands], got.src, got.dst

    def step(self, actions: dict[int, int] | np.ndarray) -> TickEvents:
        """Apply each deciding agent's action, translate, respawn leavers, advance the tick.

        ``actions``: {agent id: action}, or an integer array of one action per slot (every
        agent's, in slot order: fleet.env's, which has no dict to look up). An agent that
        decided this tick but has no entry in ``actions`` keeps going (no turn, one step
        forward). Unknown ids and actions of agents in a Wait are ignored.
        """
        cfg = self.config
        if isinstance(actions, np.ndarray) and (
            actions.shape != (len(self.ids),) or actions.dtype.kind not in "iu"
        ):
            raise ValueError(
                f"an array of actions must hold one integer per agent ({len(self.ids)}), got "
                f"shape {actions.shape} and dtype {actions.dtype}"
            )  # (before anything changes)
        if self._sensed is None or self._sensed.tick != self.tick:
            self.sense()
        deciding = self._deciding
        ev = TickEvents(tick=self.tick, step=cfg.speed, present=len(self.ids))
        # Ground truth of the decision steps of this tick (collision threshold of Algorithm 2).
        ev.decided = list(self._sensed.ids)
        hit = self._nearest < cfg.collision_distance
        ev.collided = [self.ids[k] for k in deciding[hit].tolist()]
        if ev.collided:
            ev.by_obstacle = self._by_obstacle(hit.nonzero()[0])
        ev.entered = [self.ids[k] for k in deciding[hit & ~self.colliding[deciding]].tolist()]
        self.colliding[deciding] = hit
        # Actions: rotation, then translation unless Wait (which freezes for wait_ticks).
        n = len(ev.decided)
        if isinstance(actions, np.ndarray):  # one per slot (checked above): the deciders' by their slots
            act = actions[deciding].astype(np.int64)
        else:  # (map over the dict's own get: docs/performance.md)
            act = np.fromiter(map(actions.get, ev.decided, itertools.repeat(_NO_ACTION, n)), np.int64, n)
        known = act
        if len(act) and act.view(np.uint64).max() >= N_ACTIONS:  # (a negative one too, seen unsigned)
            none = act == _NO_ACTION
            if none.any():
                ev.missing = [aid for aid, m in zip(ev.decided, none.tolist()) if m]
            known = np.where(
                (act < 0) | (act >= N_ACTIONS), KEEP_GOING, act
            )  # missing or unknown: keep going
        turn = _TURN_STEPS[known]  # each action's turn in steps, by table
        wait = (act == WAIT) if cfg.wait_enabled else np.zeros(len(deciding), dtype=bool)
        if len(deciding) == len(self.ids):  # (most ticks of a small fleet: whole arrays, no gathers)
            self.turns += turn
            self.turns %= self.directions
        else:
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
        self._cos.take(h, out=move[:, 0])  # V's direction: correctly rounded constants
        self._sin.take(h, out=move[:, 1])
        move *= cfg.speed
        src = dst = None
        if cfg.contact == "block" and len(mv):  # carts that cannot pass through anything
            mv, move, src, dst = self._settle(mv, move, moving, ev)
        if len(mv) == len(self.ids):
            self.pos += move
        else:  # (by column: quicker than a 2-D index, docs/performance.md)
            for c in (0, 1):
                col = self.pos[:, c]
                col[mv] += move[:, c]
        ev.moved = list(itertools.compress(self.ids, moving.tolist()))  # (mv's ids, at C speed)
        # Anyone outside? The least coordinate of all, then each column's largest (three
        # reductions: quicker than one along axis 0 of an (n, 2) array, docs/performance.md).
        p = self.pos
        if (
            p.min(initial=0.0) < 0
            or p[:, 0].max(initial=0.0) >= self.width
            or p[:, 1].max(initial=0.0) >= self.height
        ):
            out = (
                (self.pos[:, 0] < 0)
                | (self.pos[:, 0] >= self.width)
                | (self.pos[:, 1] < 0)
                | (self.pos[:, 1] >= self.height)
            )
            ks = np.nonzero(out)[0]
            self.pos[ks] = self.start_pos[ks]
            if cfg.respawn_heading == "start":
                self.turns[ks] = self.start_turns[ks]
            self.respawned[ks] = True
            self.colliding[ks] = False
            ev.left = [self.ids[k] for k in ks.tolist()]
        if self.cargo is not None:  # the bags, on where the carts are now
            ev.bags = self.cargo.step(self.tick, self.ids, self.pos)
        self._jams(ev, moving, src, dst)
        self.tick += 1
        return ev

    def _jams(self, ev: TickEvents, moved: np.ndarray, src, dst) -> None:
        """The tick's stuck and deadlocked carts (fleet.world.jams) into ``ev``: from who moved,
        who has a task (a scenario's carts: idle ones have none) and the blocked pairs."""
        busy = None
        if self.cargo is not None:
            busy = np.array(self.cargo.tasks(self.ids), dtype=np.int64) != 0
        if src is None:  # (no contact block: no pair)
            got = self.jams.step(self.still, self.jammed, moved, busy)
        else:
            got = self.jams.step(self.still, self.jammed, moved, busy, src, dst)
        if len(got.stuck):
            ev.stuck = [self.ids[k] for k in got.stuck.tolist()]
        if len(got.deadlocked):
            ev.deadlocked = [self.ids[k] for k in got.deadlocked.tolist()]
            ev.deadlocks = got.new
