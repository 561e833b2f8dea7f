"""The world's configuration: plain data, stdlib only (learners read it from the world).

Defaults follow the paper where it gives a value (1184x761 px, 250 obstacles, 100 px sensor,
10 degree turns, 10 tick waits, 125 ticks per second, the 10 px collision threshold of
Algorithm 2); the values the paper leaves unstated (speed, obstacle radius, agent size,
border spacing) are our choices, documented in docs/paper.md.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

from fleet.wire.arith import directions_of
from fleet.wire.errors import ConfigError
from fleet.wire.messages import MAX_AGENTS

__all__ = [
    "ALLOCATIONS",
    "CONTACTS",
    "DISTANCES",
    "MAX_OBSTACLES",
    "MAX_SCENARIO_CHARS",
    "MAX_SIDE",
    "MAX_WALLS",
    "MAX_STUCK_S",
    "RESPAWN_HEADINGS",
    "STUCK_S",
    "WorldConfig",
    "parse_size",
]

#: Largest environment side we accept, in pixels: far beyond any experiment, small enough
#: that a typo (an extra zero or three) is caught instead of allocating a huge border.
MAX_SIDE = 100_000
#: The most obstacles a world holds (the most agents: the contract's MAX_AGENTS).
MAX_OBSTACLES = 1_000_000
#: The most wall segments a world holds (a scenario's: fleet.wire.scenario).
MAX_WALLS = 10_000

#: What the sensor's distances run to (docs/paper.md, interpretation 14).
DISTANCES = ("centre", "surface")
#: The heading of an agent put back at its start after a leave (interpretation 15).
RESPAWN_HEADINGS = ("start", "keep")
#: How bags are given to carts (fleet.baggage.tasks): the contract net, or one allocator
ALLOCATIONS = ("nearest", "mediator")
#: What a cart meets: "pass" (the paper's world: a collision is counted, never felt) or "block"
#: (contact physics: fleet.world.contact, docs/baggage.md)
CONTACTS = ("pass", "block")
#: stuck_s's default (docs/formats.md, "Contacts, stuck carts and deadlocks"): a third of the
#: shipped hall's median delivery (about 15 s), and 60 times a Wait (0.08 s at 125 Hz)
STUCK_S = 5.0
#: The longest stuck_s (about 11.6 days)
MAX_STUCK_S = 1e6


#: The longest scenario a world config carries (its JSON text): a million walls' worth is not one.
MAX_SCENARIO_CHARS = 4_000_000


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines a world; equal configs and seeds give equal worlds."""

    width: float = 1184.0
    height: float = 761.0
    n_obstacles: int = 250
    n_agents: int = 25
    border: bool = True
    border_spacing: float = 20.0
    obstacle_radius: float = 5.0
    agent_size: float = 10.0
    speed: float = 1.0
    turn_deg: float = 10.0
    wait_ticks: int = 10
    wait_enabled: bool = True
    sensor_range: float = 100.0
    collision_distance: float = 10.0
    tick_rate: float = 125.0
    seed: int = 0
    #: What a distance is measured to: "centre" (formulas (3) and (4): the obstacle's
    #: coordinates, centre to centre) or "surface" (to the nearest point of its disc, floored at 0)
    distance: str = "centre"
    #: An agent that leaves is put back at its start; "start": with its start heading too,
    #: "keep": with the heading it left with (the paper says only "original starting location")
    respawn_heading: str = "start"
    #: The second sensor (the paper's section 5.1): each scan says which of its entries are
    #: other agents (``sense``'s ``o``: the count of obstacles, listed first)
    second_sensor: bool = False
    #: Odometry: each scan tells its agent its own pose (``sense``'s ``p``), for negotiation
    odometry: bool = False
    #: Walls (a scenario's: fleet.wire.scenario): segments (x0, y0, x1, y1), laid as obstacle
    #: discs of ``obstacle_radius`` at most ``border_spacing`` apart, like the border
    walls: tuple = ()
    #: Where agents start (a scenario's depot): (x, y, radius) or () for anywhere free. They
    #: start at free spots in a square round it, as wide as the radius or as ``depot_reach``
    #: needs for the fleet, whichever is the more
    depot: tuple = ()
    #: A scenario with stations, as ``fleet.wire.scenario.Scenario.to_json`` writes it (text: a
    #: config stays hashable, and this module does not import that one): the world serves its
    #: bags and tells each cart its next waypoint (fleet.baggage.cargo). "": no bags (walls and a
    #: depot alone need only the two fields above)
    scenario: str = ""
    #: How a scenario's bags are given to carts: "nearest" (the stations' contract net: each
    #: pickup calls its oldest bag on its own key, idle carts answer with their distance, the
    #: nearest answer gets it) or "mediator" (one allocator with the overview, the mediator
    #: process: fleet.baggage.tasks, fleet.wire.bids.assign)
    allocation: str = "nearest"
    #: Contact (``CONTACTS``): "pass", the paper's, every cart moves its full step whatever lies
    #: there; "block", carts are discs that cannot pass through obstacles, walls, the border or
    #: one another (fleet.world.contact: a move that would overlap is cancelled)
    contact: str = "pass"
    #: Seconds a cart must stand before it counts (fleet.world.jams): a cart with a task that has
    #: not moved for more than this is stuck; carts blocked by one another for more than this are
    #: a deadlock. Figures only: the world moves the same whatever it is
    stuck_s: float = STUCK_S

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError naming the first invalid field."""
        self._check_walls()
        if self.scenario is None:  # (a message's null: no scenario)
            object.__setattr__(self, "scenario", "")
        if (
            not isinstance(self.scenario, str)
            or len(self.scenario) > MAX_SCENARIO_CHARS
            or (self.scenario and not self.scenario.startswith("{"))
        ):
            raise ConfigError(
                f"scenario must be a scenario's JSON text of at most {MAX_SCENARIO_CHARS} characters "
                "(Scenario.to_json) or empty"
            )
        for name in ("width", "height"):
            v = getattr(self, name)
            if not _finite(v) or not (2 * self.agent_size < v <= MAX_SIDE):
                raise ConfigError(
                    f"{name} must be more than twice the agent size ({2 * self.agent_size:g}) "
                    f"and at most {MAX_SIDE}, got {v!r}"
                )
        # every bound is one a world makes sense within (and that keeps every figure finite)
        bounds = {
            "border_spacing": (1.0, MAX_SIDE, "px"),
            "obstacle_radius": (0.1, 500.0, "px"),
            "agent_size": (0.1, 500.0, "px"),
            "sensor_range": (1.0, 10_000.0, "px"),
            "tick_rate": (1.0, 10_000.0, "ticks per second"),
        }
        for name, (lo, hi, unit) in bounds.items():
            v = getattr(self, name)
            if not _finite(v) or not (lo <= v <= hi):
                raise ConfigError(f"{name} must be in [{lo:g}, {hi:g}] {unit}, got {v!r}")
        if not _finite(self.speed) or not (0 < self.speed <= self.sensor_range):
            raise ConfigError(
                f"speed must be positive and at most the sensor range ({self.sensor_range:g} px "
                f"per tick: a step it cannot see), got {self.speed!r}"
            )
        for name in ("n_obstacles", "n_agents", "wait_ticks"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ConfigError(f"{name} must be a non-negative integer, got {v!r}")
        if self.n_obstacles > MAX_OBSTACLES or self.n_agents > MAX_AGENTS:
            raise ConfigError(f"too many objects: {self.n_obstacles} obstacles, {self.n_agents} agents")
        most = int(self.width * self.height // (self.agent_size * self.agent_size))
        if self.n_agents > most:
            raise ConfigError(
                f"{self.n_agents} agents of {self.agent_size:g} px do not fit in {self.width:g}x"
                f"{self.height:g} px: at most {most} (one agent per {self.agent_size:g}x"
                f"{self.agent_size:g} px); give a larger --size or fewer --agents"
            )
        if not 1 <= self.wait_ticks <= 1_000_000:
            raise ConfigError(f"wait_ticks must be in 1-1000000, got {self.wait_ticks}")
        if not _finite(self.turn_deg):
            raise ConfigError(f"turn_deg must be a finite number of degrees, got {self.turn_deg!r}")
        try:  # headings live on the lattice of whole turn steps (docs/protocol.md, "Arithmetic")
            directions_of(self.turn_deg)
        except ValueError as e:
            raise ConfigError(f"turn_deg: {e}") from None
        if not _finite(self.collision_distance) or not (0 < self.collision_distance <= self.sensor_range):
            raise ConfigError(
                f"collision_distance must be in (0, sensor_range={self.sensor_range:g}], "
                f"got {self.collision_distance!r}"
            )
        for name, allowed in (
            ("distance", DISTANCES),
            ("respawn_heading", RESPAWN_HEADINGS),
            ("allocation", ALLOCATIONS),
            ("contact", CONTACTS),
        ):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("second_sensor", "odometry"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.contact == "block":
            # (only endpoints are compared: a step as long as a cart could pass through one)
            if not self.speed < self.agent_size:
                raise ConfigError(
                    f"contact block needs a step shorter than a cart ({self.agent_size:g} px), "
                    f"got speed {self.speed:g}"
                )
            if not self.border:
                raise ConfigError(
                    "contact block needs the border (carts stay inside a walled world; give --border)"
                )
        if not _finite(self.stuck_s) or not (0 < self.stuck_s <= MAX_STUCK_S):
            raise ConfigError(f"stuck_s must be in (0, {MAX_STUCK_S:g}] seconds, got {self.stuck_s!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**63:
            raise ConfigError(f"seed must be an integer in [0, 2^63), got {self.seed!r}")

    def _check_walls(self) -> None:
        """``walls`` as a tuple of 4-tuples of floats (lists, from a message, become tuples),
        each end inside the world."""
        w = self.walls
        if not isinstance(w, (list, tuple)) or len(w) > MAX_WALLS:
            raise ConfigError(f"walls must be a list of at most {MAX_WALLS} segments [x0, y0, x1, y1]")
        out = []
        for seg in w:
            if not isinstance(seg, (list, tuple)) or len(seg) != 4 or not all(_finite(v) for v in seg):
                raise ConfigError(
                    f"walls: each segment must be 4 finite numbers [x0, y0, x1, y1], got {seg!r:.60}"
                )
            x0, y0, x1, y1 = (float(v) for v in seg)
            if (
                _finite(self.width)
                and _finite(self.height)
                and not (
                    0.0 <= min(x0, x1)
                    and max(x0, x1) <= self.width
                    and 0.0 <= min(y0, y1)
                    and max(y0, y1) <= self.height
                )
            ):
                raise ConfigError(
                    f"walls: the segment ({x0:g}, {y0:g})-({x1:g}, {y1:g}) leaves the "
                    f"{self.width:g}x{self.height:g} world"
                )
            out.append((x0, y0, x1, y1))
        s = self.border_spacing
        if out and _finite(s) and s >= 1.0:  # the discs they are laid as: bounded like the obstacles
            discs = 0
            for x0, y0, x1, y1 in out:
                discs += math.ceil(math.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0)) / s) + 1
            if discs > MAX_OBSTACLES:
                raise ConfigError(
                    f"walls: {discs} obstacle discs at {s:g} px apart, more than a world holds "
                    f"({MAX_OBSTACLES}); give fewer or shorter walls, or a larger spacing"
                )
        object.__setattr__(self, "walls", tuple(out))
        d = self.depot
        if isinstance(d, list) and not d:
            d = ()  # (a message's empty list: no depot)
            object.__setattr__(self, "depot", d)
        if d != ():
            if (
                not isinstance(d, (list, tuple))
                or len(d) != 3
                or not all(_finite(v) for v in d)
                or not d[2] > 0
            ):
                raise ConfigError(
                    f"depot must be [x, y, radius] (finite, radius positive) or empty, got {d!r:.60}"
                )
            x, y, r = (float(v) for v in d)
            if (
                _finite(self.width)
                and _finite(self.height)
                and not (0 <= x <= self.width and 0 <= y <= self.height)
            ):
                raise ConfigError(
                    f"depot: ({x:g}, {y:g}) is outside the {self.width:g}x{self.height:g} world"
                )
            object.__setattr__(self, "depot", (x, y, r))

    def depot_reach(self) -> float:
        """Half the side of the square agents start in round the depot: its radius, or enough
        room for the fleet (twice the area of one free spot per agent), whichever is the more."""
        spot = 2 * self.collision_distance
        return max(float(self.depot[2]), math.sqrt(2.0 * self.n_agents) * spot / 2)

    @property
    def directions(self) -> int:
        """How many headings an agent can have: 360 / turn_deg (the turn steps of a full turn)."""
        return directions_of(self.turn_deg)

    def replace(self, **changes: object) -> "WorldConfig":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "WorldConfig":
        """Build from a plain map, ignoring unknown keys (newer worlds may add some)."""
        known = {f.name: f.type for f in dataclasses.fields(cls)}
        kwargs = {}
        for k, v in data.items():
            if k in known:
                kwargs[k] = v
        try:
            return cls(**kwargs)
        except TypeError as e:
            raise ConfigError(f"bad world configuration: {e}") from None


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")


def parse_size(text: str) -> tuple[int, int]:
    """Parse 'WxH' (pixels) into (W, H); ConfigError on anything else."""
    m = _SIZE.match(text or "")
    if not m:
        raise ConfigError(f"size must look like WIDTHxHEIGHT, e.g. 1184x761, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w <= 0 or h <= 0:
        raise ConfigError(f"size must be positive in both dimensions, got {text!r}")
    return w, h
