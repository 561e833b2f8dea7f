"""Scenarios from files: a layout (walls, stations, a depot, lanes) and its bag arrivals.

A scenario is a TOML file (docs/formats.md, "Scenario files"); ``load_scenario(path)`` reads
and checks every field, and refuses a bad one with one line naming the file and the field
(``ConfigError``). Plain data and stdlib only, like the rest of the contract: the world lays
the walls as obstacle discs (``wall_points``) so that sensing and the encoders stay the
paper's, and ``fleet.baggage.lanes`` turns the lanes into routes.

Geometry uses only exactly rounded operations (+ - * / and sqrt: docs/protocol.md,
"Arithmetic"), so a scenario lays the same discs on every machine.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from fleet.wire.errors import ConfigError
from fleet.wire.messages import MAX_AGENTS
from fleet.wire.toml import read_toml
from fleet.wire.world_config import CONTACTS, MAX_SIDE, MAX_WALLS, WorldConfig

__all__ = [
    "DEFAULT_CARTS",
    "LADDER",
    "MAX_EDGES",
    "MAX_RATE",
    "MAX_SCENARIO_BYTES",
    "MAX_STATIONS",
    "MAX_WAYPOINTS",
    "ROLES",
    "SHIPPED",
    "Scenario",
    "Station",
    "load_scenario",
    "parse_scenario",
    "point_segment_distance",
    "shipped_path",
    "wall_points",
]

#: A scenario's fleet size when its file gives none (``carts``).
DEFAULT_CARTS = 8
#: The largest scenario file read.
MAX_SCENARIO_BYTES = 1 << 20
#: The most stations, waypoints and lane edges a scenario may have (walls: MAX_WALLS).
MAX_STATIONS = 256
MAX_WAYPOINTS = 10_000
MAX_EDGES = 50_000
#: The most bags an hour one pickup may see (about one a second).
MAX_RATE = 3600.0
#: The roles a station can have: where bags appear, and where they go.
ROLES = ("pickup", "dropoff")


@dataclass(frozen=True)
class Station:
    """A named place a cart stops at: ``pickup`` (check-in or transfer belts: bags appear here
    at ``rate`` bags per hour, bound for the dropoffs by ``weights``) or ``dropoff`` (make-up
    carousels, gates). A cart is at the station when its centre is within ``radius``."""

    name: str
    role: str
    x: float
    y: float
    radius: float = 15.0
    rate: float = 0.0  # bags per hour (pickups)
    weights: tuple[tuple[str, float], ...] = ()  # (dropoff, weight): where its bags go (pickups)


@dataclass(frozen=True)
class Scenario:
    """A layout and its arrivals. ``walls``: segments (x0, y0, x1, y1), rectangles given as their
    four sides; ``waypoints``: (name, x, y); ``edges``: (name, name) pairs over waypoints,
    stations and ``"depot"`` (empty: ``fleet.baggage.lanes`` builds a grid of lanes)."""

    name: str
    width: float
    height: float
    obstacles: int = 0
    border: bool = True
    spacing: float = 20.0
    walls: tuple[tuple[float, float, float, float], ...] = ()
    stations: tuple[Station, ...] = ()
    depot: tuple[float, float, float] = (0.0, 0.0, 40.0)  # x, y, radius: where carts start
    waypoints: tuple[tuple[str, float, float], ...] = ()
    edges: tuple[tuple[str, str], ...] = ()
    #: what a cart meets (WorldConfig.contact): a scenario's carts are solid unless it says "pass"
    contact: str = "block"
    #: the scenario's own fleet size: `fleet run --scenario` without --agents runs this many
    carts: int = DEFAULT_CARTS
    source: str = field(default="", compare=False)

    @property
    def pickups(self) -> tuple[Station, ...]:
        return tuple(s for s in self.stations if s.role == "pickup")

    @property
    def dropoffs(self) -> tuple[Station, ...]:
        return tuple(s for s in self.stations if s.role == "dropoff")

    def station(self, name: str) -> Station:
        for s in self.stations:
            if s.name == name:
                return s
        raise KeyError(name)

    def wall_points(self) -> list[tuple[float, float]]:
        """The centres of the obstacle discs the walls are laid as (``wall_points``)."""
        return wall_points(self.walls, self.spacing)

    def world_config(self, **fields) -> WorldConfig:
        """The WorldConfig of this layout (its size, random obstacles, border, spacing, walls,
        depot and contact) with ``fields`` for the rest."""
        return WorldConfig(**{**self.world_fields(), "scenario": "", **fields})

    def nodes(self) -> dict[str, tuple[float, float]]:
        """Every place the lanes may name: the waypoints, the stations and ``depot``."""
        out = {name: (x, y) for name, x, y in self.waypoints}
        out.update((s.name, (s.x, s.y)) for s in self.stations)
        out["depot"] = self.depot[:2]
        return out

    def to_dict(self) -> dict:
        """The scenario as plain data, ``from_dict`` reading it back (``to_json``: the form a
        run's world config carries). Its contact is not in it: the world config's own
        ``contact`` field carries that (so a scenario's JSON is the same under either)."""
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "obstacles": self.obstacles,
            "border": self.border,
            "spacing": self.spacing,
            "walls": [list(w) for w in self.walls],
            "stations": [
                {
                    "name": s.name,
                    "role": s.role,
                    "at": [s.x, s.y],
                    "radius": s.radius,
                    "rate": s.rate,
                    "to": dict(s.weights),
                }
                for s in self.stations
            ],
            "depot": list(self.depot),
            "waypoints": [list(w) for w in self.waypoints],
            "edges": [list(e) for e in self.edges],
        }

    def world_fields(self) -> dict:
        """The WorldConfig fields this scenario sets: its area, obstacles, border, walls, depot
        and contact ("block" unless the file says otherwise), and (with stations) itself, whose
        bags the world then serves."""
        return dict(
            width=self.width,
            height=self.height,
            n_obstacles=self.obstacles,
            border=self.border,
            border_spacing=self.spacing,
            walls=self.walls,
            depot=self.depot,
            contact=self.contact,
            scenario=self.to_json() if self.stations else "",
        )

    def to_json(self) -> str:
        """``to_dict`` as canonical JSON text (floats exact: Python writes the shortest repr that
        reads back to the same double): the form a WorldConfig carries."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str, where: str = "scenario") -> "Scenario":
        try:
            d = json.loads(text)
        except (ValueError, RecursionError) as e:
            raise ConfigError(f"{where}: not a scenario's JSON ({type(e).__name__})") from None
        if not isinstance(d, dict):
            raise ConfigError(f"{where}: not a scenario's JSON (a {type(d).__name__})")
        return cls.from_dict(d, where)

    @classmethod
    def from_dict(cls, d: dict, where: str = "scenario") -> "Scenario":
        """The inverse of ``to_dict``, checked as a file is."""
        try:
            return cls(
                name=d["name"],
                width=d["width"],
                height=d["height"],
                obstacles=d["obstacles"],
                border=d["border"],
                spacing=d["spacing"],
                walls=tuple(tuple(float(v) for v in w) for w in d["walls"]),
                stations=tuple(
                    Station(
                        s["name"],
                        s["role"],
                        float(s["at"][0]),
                        float(s["at"][1]),
                        float(s["radius"]),
                        float(s["rate"]),
                        tuple((k, float(v)) for k, v in s["to"].items()),
                    )
                    for s in d["stations"]
                ),
                depot=tuple(float(v) for v in d["depot"]),
                waypoints=tuple((w[0], float(w[1]), float(w[2])) for w in d["waypoints"]),
                edges=tuple((e[0], e[1]) for e in d["edges"]),
                source=where,
            )
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise ConfigError(f"{where}: not a scenario ({type(e).__name__}: {e})") from None


def wall_points(walls, spacing: float) -> list[tuple[float, float]]:
    """The centres of the obstacle discs that walls are laid as: along each segment its ends
    and evenly between them, at most ``spacing`` apart (as the border), each point once (a
    corner two walls share is one disc)."""
    out, seen = [], set()
    for x0, y0, x1, y1 in walls:
        dx, dy = x1 - x0, y1 - y0
        n = max(1, math.ceil(math.sqrt(dx * dx + dy * dy) / spacing))  # portable: sqrt, then an integer
        for k in range(n + 1):
            p = (x0 + dx * k / n, y0 + dy * k / n) if k < n else (x1, y1)
            if p not in seen:
                seen.add(p)
                out.append(p)
    return out


# ------------------------------------------------------------------ reading a file
#: The scenarios fleet ships (scenarios/ in the repository, ``fleet.scenarios`` installed).
SHIPPED = ("open", "hall", "pier")


#: The learning ladder's own layouts (issue 48), shipped beside them: L0 a lane (one cart, no
#: obstacles, a pickup and a dropoff 400 px apart), L1 the same among 100 random obstacles.
LADDER = ("lane", "lane-obstacles")


def shipped_path(name: str) -> Path:
    """The file of the shipped scenario ``name`` (one of SHIPPED or LADDER): beside this package's
    folder, in the checkout (scenarios/) as installed (fleet/scenarios/, package data)."""
    return Path(__file__).resolve().parent.parent / "scenarios" / f"{name}.toml"


def load_scenario(path: str | Path) -> Scenario:
    """Read and check the scenario file ``path`` (or a shipped scenario's name: ``hall``);
    ConfigError (one line naming the file and the field) for anything wrong with it."""
    if str(path) in SHIPPED + LADDER and not Path(path).exists():
        path = shipped_path(str(path))
    path = Path(path)
    data = read_toml(path, MAX_SCENARIO_BYTES, what="scenario")
    sc = parse_scenario(data, str(path), default_name=path.stem)
    return sc


def parse_scenario(data: dict, where: str = "scenario", default_name: str = "scenario") -> Scenario:
    """A Scenario from the parsed TOML ``data`` (``where``: the file, for the messages)."""
    f = _Fields(where)
    f.known(data, "", ("name", "carts", "world", "walls", "stations", "depot", "lanes"))
    name = f.text(data, "name", "", default=default_name)
    carts = f.integer(data, "carts", "", DEFAULT_CARTS, 1, MAX_AGENTS)
    world = f.table(data, "world", "", required=True)
    f.known(world, "world", ("size", "obstacles", "border", "spacing", "contact"))
    w, h = f.pair(world, "size", "world", lo=1.0, hi=float(MAX_SIDE))
    obstacles = f.integer(world, "obstacles", "world", 0, 0, 1_000_000)
    border = f.boolean(world, "border", "world", True)
    spacing = f.number(world, "spacing", "world", 20.0, 1.0, float(MAX_SIDE))
    contact = f.choice(world, "contact", "world", "block", CONTACTS)
    if contact == "block" and not border:
        raise ConfigError(
            f'{where}: world.contact = "block" (the default) needs world.border = true: carts stay '
            'inside a walled world (or set contact = "pass")'
        )

    walls = []
    for i, wall in enumerate(f.array(data, "walls", "", MAX_WALLS)):
        at = f"walls[{i}]"
        f.known(wall, at, ("from", "to", "rect"))
        if "rect" in wall:
            if "from" in wall or "to" in wall:
                raise ConfigError(f"{where}: {at}: give either rect or from and to, not both")
            x, y, rw, rh = f.numbers(wall, "rect", at, 4)
            if not (rw > 0 and rh > 0):
                raise ConfigError(
                    f"{where}: {at}.rect: width and height must be positive, got {rw:g}, {rh:g}"
                )
            walls += [
                (x, y, x + rw, y),
                (x + rw, y, x + rw, y + rh),
                (x + rw, y + rh, x, y + rh),
                (x, y + rh, x, y),
            ]
        else:
            x0, y0 = f.pair(wall, "from", at)
            x1, y1 = f.pair(wall, "to", at)
            if (x0, y0) == (x1, y1):
                raise ConfigError(f"{where}: {at}: from and to are the same point")
            walls.append((x0, y0, x1, y1))
    for i, (x0, y0, x1, y1) in enumerate(walls):
        if not all(0.0 <= v <= lim for v, lim in ((x0, w), (x1, w), (y0, h), (y1, h))):
            raise ConfigError(
                f"{where}: a wall leaves the {w:g}x{h:g} world: ({x0:g}, {y0:g})-({x1:g}, {y1:g})"
            )
    if len(walls) > MAX_WALLS:
        raise ConfigError(f"{where}: walls: more than {MAX_WALLS} segments")

    stations, names = [], set()
    for i, st in enumerate(f.array(data, "stations", "", MAX_STATIONS, required=True)):
        at = f"stations[{i}]"
        f.known(st, at, ("name", "role", "at", "radius", "rate", "to"))
        sname = f.text(st, "name", at, required=True)
        if sname in names or sname == "depot":
            raise ConfigError(
                f"{where}: {at}.name: {sname!r} is "
                + ("a name the depot has" if sname == "depot" else "given to two stations")
            )
        names.add(sname)
        role = f.text(st, "role", at, required=True)
        if role not in ROLES:
            raise ConfigError(f"{where}: {at}.role: must be one of {', '.join(ROLES)}, got {role!r}")
        x, y = f.pair(st, "at", at)
        radius = f.number(st, "radius", at, 15.0, 1.0, 1000.0)
        if role == "pickup":
            rate = f.number(st, "rate", at, None, 0.0, MAX_RATE, required=True)
            to = f.table(st, "to", at)
            weights = tuple((str(k), f.number(to, k, f"{at}.to", None, 0.0, 1e9, required=True)) for k in to)
        else:
            for k in ("rate", "to"):
                if k in st:
                    raise ConfigError(
                        f"{where}: {at}.{k}: only a pickup station has one ({sname!r} is a dropoff)"
                    )
            rate, weights = 0.0, ()
        stations.append(Station(sname, role, x, y, radius, rate, weights))
    drop_names = {s.name for s in stations if s.role == "dropoff"}
    if not any(s.role == "pickup" for s in stations):
        raise ConfigError(f"{where}: stations: no pickup station (a scenario needs somewhere bags appear)")
    if not drop_names:
        raise ConfigError(f"{where}: stations: no dropoff station (a scenario needs somewhere bags go)")
    fixed = []
    for i, s in enumerate(stations):
        if s.role != "pickup":
            fixed.append(s)
            continue
        for k, _ in s.weights:
            if k not in drop_names:
                raise ConfigError(
                    f"{where}: stations[{i}].to: {k!r} is not a dropoff station"
                    f" (dropoffs: {', '.join(sorted(drop_names))})"
                )
        weights = s.weights or tuple((d.name, 1.0) for d in stations if d.role == "dropoff")
        if not any(v > 0 for _, v in weights):
            raise ConfigError(f"{where}: stations[{i}].to: every weight is 0 (its bags would go nowhere)")
        fixed.append(Station(s.name, s.role, s.x, s.y, s.radius, s.rate, weights))
    stations = fixed

    depot_t = f.table(data, "depot", "", required=True)
    f.known(depot_t, "depot", ("at", "radius"))
    dx, dy = f.pair(depot_t, "at", "depot")
    depot = (dx, dy, f.number(depot_t, "radius", "depot", 40.0, 1.0, float(MAX_SIDE)))

    lanes = f.table(data, "lanes", "")
    f.known(lanes, "lanes", ("waypoints", "edges"))
    wps, taken = [], names | {"depot"}
    wp_t = f.table(lanes, "waypoints", "lanes")
    if len(wp_t) > MAX_WAYPOINTS:
        raise ConfigError(f"{where}: lanes.waypoints: more than {MAX_WAYPOINTS}")
    for k in wp_t:
        if len(k) > 64 or not k.isprintable() or not k.strip():
            raise ConfigError(
                f"{where}: lanes.waypoints: {k[:64]!r} is not a name of 1-64 printable characters"
            )
        if k in taken:
            raise ConfigError(f"{where}: lanes.waypoints.{k}: a station or the depot has that name")
        x, y = f.pair(wp_t, k, "lanes.waypoints")
        wps.append((str(k), x, y))
    known_nodes = taken | {n for n, _, _ in wps}
    edges = []
    for i, e in enumerate(f.array(lanes, "edges", "lanes", MAX_EDGES, tables=False)):
        at = f"lanes.edges[{i}]"
        if not (isinstance(e, list) and len(e) >= 2 and all(isinstance(v, str) for v in e)):
            raise ConfigError(f"{where}: {at}: must be a list of two or more place names, got {e!r}")
        for v in e:
            if v not in known_nodes:
                raise ConfigError(f"{where}: {at}: {v!r} is no waypoint, station or the depot")
        edges += [(a, b) for a, b in zip(e, e[1:]) if a != b]  # a list of names is a path of lanes
    if wps and not edges:
        raise ConfigError(f"{where}: lanes: waypoints but no edges between them")

    sc = Scenario(
        name,
        w,
        h,
        obstacles,
        border,
        spacing,
        tuple(walls),
        tuple(stations),
        depot,
        tuple(wps),
        tuple(edges),
        contact,
        carts,
        source=where,
    )
    _check_places(sc, where)
    return sc


def _check_places(sc: Scenario, where: str) -> None:
    """Every station, the depot and every waypoint inside the world and clear of the walls."""
    clear = 5.0  # px between a place's edge and a wall's line (an obstacle disc's radius)
    places = [(f"station {s.name!r}", s.x, s.y, s.radius) for s in sc.stations]
    places.append(("the depot", sc.depot[0], sc.depot[1], sc.depot[2]))
    places += [(f"waypoint {n!r}", x, y, 0.0) for n, x, y in sc.waypoints]
    for what, x, y, r in places:
        if not (0.0 <= x <= sc.width and 0.0 <= y <= sc.height):
            raise ConfigError(
                f"{where}: {what} at ({x:g}, {y:g}) is outside the {sc.width:g}x{sc.height:g} world"
            )
        for x0, y0, x1, y1 in sc.walls:
            d = point_segment_distance(x, y, x0, y0, x1, y1)
            if d < r + clear:
                raise ConfigError(
                    f"{where}: {what} at ({x:g}, {y:g}) is inside a wall "
                    f"(({x0:g}, {y0:g})-({x1:g}, {y1:g}) is {d:.1f} px from it)"
                )


def point_segment_distance(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """The distance from (px, py) to the segment (x0, y0)-(x1, y1) (portable operations only)."""
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else ((px - x0) * dx + (py - y0) * dy) / ll
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    ex, ey = px - (x0 + t * dx), py - (y0 + t * dy)
    return math.sqrt(ex * ex + ey * ey)


class _Fields:
    """Typed reads of a parsed TOML table, each error one line naming the file and the field."""

    def __init__(self, where: str) -> None:
        self.where = where

    def _bad(self, at: str, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.where}: {at + '.' if at else ''}{key}: {msg}")

    def known(self, table: dict, at: str, keys: tuple) -> None:
        for k in table:
            if k not in keys:
                raise ConfigError(
                    f"{self.where}: {at + '.' if at else ''}{k}: unknown field "
                    f"(expected one of {', '.join(keys)})"
                )

    def table(self, d: dict, key: str, at: str, required: bool = False) -> dict:
        if key not in d:
            if required:
                raise self._bad(at, key, "missing")
            return {}
        v = d[key]
        if not isinstance(v, dict):
            raise self._bad(at, key, f"must be a table, got {_shown(v)}")
        return v

    def array(
        self, d: dict, key: str, at: str, most: int, required: bool = False, tables: bool = True
    ) -> list:
        if key not in d:
            if required:
                raise self._bad(at, key, "missing")
            return []
        v = d[key]
        if not isinstance(v, list) or (tables and not all(isinstance(x, dict) for x in v)):
            raise self._bad(
                at, key, f"must be an array of {'tables' if tables else 'values'}, got {_shown(v)}"
            )
        if len(v) > most:
            raise self._bad(at, key, f"more than {most}")
        if required and not v:
            raise self._bad(at, key, "empty")
        return v

    def text(self, d: dict, key: str, at: str, default: str | None = None, required: bool = False) -> str:
        if key not in d:
            if required:
                raise self._bad(at, key, "missing")
            return default
        v = d[key]
        if not isinstance(v, str) or not v.strip() or len(v) > 64 or not v.isprintable():
            raise self._bad(at, key, f"must be a name of 1-64 printable characters, got {_shown(v)}")
        return v

    def boolean(self, d: dict, key: str, at: str, default: bool) -> bool:
        v = d.get(key, default)
        if not isinstance(v, bool):
            raise self._bad(at, key, f"must be true or false, got {_shown(v)}")
        return v

    def choice(self, d: dict, key: str, at: str, default: str, choices: tuple) -> str:
        v = d.get(key, default)
        if v not in choices:
            raise self._bad(at, key, f"must be one of {', '.join(map(repr, choices))}, got {_shown(v)}")
        return v

    def integer(self, d: dict, key: str, at: str, default: int, lo: int, hi: int) -> int:
        v = d.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self._bad(at, key, f"must be an integer in [{lo}, {hi}], got {_shown(v)}")
        return v

    def number(
        self, d: dict, key: str, at: str, default, lo: float, hi: float, required: bool = False
    ) -> float:
        if key not in d and required:
            raise self._bad(at, key, "missing")
        v = d.get(key, default)
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or not lo <= v <= hi
        ):
            raise self._bad(at, key, f"must be a finite number in [{lo:g}, {hi:g}], got {_shown(v)}")
        return float(v)

    def numbers(self, d: dict, key: str, at: str, n: int) -> list[float]:
        if key not in d:
            raise self._bad(at, key, "missing")
        v = d[key]
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
            )
        ):
            raise self._bad(at, key, f"must be {n} finite numbers, got {_shown(v)}")
        return [float(x) for x in v]

    def pair(
        self, d: dict, key: str, at: str, lo: float = -math.inf, hi: float = math.inf
    ) -> tuple[float, float]:
        a, b = self.numbers(d, key, at, 2)
        if not (lo <= a <= hi and lo <= b <= hi):
            raise self._bad(at, key, f"must lie in [{lo:g}, {hi:g}], got [{a:g}, {b:g}]")
        return a, b


def _shown(v) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."
