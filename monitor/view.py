"""The dashboard's view model: what the page shows, as plain data. Pure (no Zenoh, no aiohttp).

The monitor process stores the latest world snapshot here as it arrives (bytes, decoded only
when a page asks for a frame), adds a chart point on every flush and keeps the Q-tables agents
sent; the dashboard's thread asks for ``frame()``. A malformed snapshot is counted once and
forgotten.
"""

from __future__ import annotations

import collections
import math
import re
import threading
import time

from fleet.wire.errors import ProtocolError
from fleet.wire.messages import decode

#: Positions kept per agent for its trail; chart points kept (one per flush, 0.5 s).
TRAIL = 40
CHART = 3000
#: Seconds without a frame asked for after which the dashboard is not watched: the monitor
#: stops taking the world's snapshots, and the world stops building and sending them (unless
#: a recorder or a mediator takes them).
WATCH_IDLE_S = 5.0


class Watch:
    """Whether anyone watches the dashboard: a page asked for a frame within ``idle_s`` (a new
    run counts as watched at first, so a page opened at once has the world from its first
    frame). A world of 2,000 agents among 20,000 obstacles sends 800 kB a snapshot, ten a
    second, which nobody needs while no page is open (docs/performance.md)."""

    def __init__(self, idle_s: float = WATCH_IDLE_S, now=time.monotonic) -> None:
        self.idle_s, self._now = idle_s, now
        self._at = now()

    def seen(self) -> None:
        """A page asked for a frame (called from the dashboard's thread)."""
        self._at = self._now()

    def watched(self) -> bool:
        return self._now() - self._at < self.idle_s


class DashboardView:
    def __init__(self, approach: str, n_states: int) -> None:
        self.approach, self.n_states = approach, n_states
        self._lock = threading.Lock()
        self._snapshot: bytes | None = None
        self._snap: dict | None = None
        self._tick = -1
        self.trails: dict[int, collections.deque] = {}
        self.chart: collections.deque = collections.deque(maxlen=CHART)
        self._chart_last = (time.monotonic(), 0)
        self.qtables: dict[int, dict] = {}
        self.rejected = 0

    def snapshot(self, data: bytes) -> None:
        """The world's latest ``snapshot`` message (kept as bytes until a frame needs it)."""
        self._snapshot = data

    def chart_point(self, status: dict, now: float | None = None) -> None:
        """One point of the charts from the monitor's status; the speed since the last point."""
        now = time.monotonic() if now is None else now
        t_prev, tick_prev = self._chart_last
        rate = (status["tick"] - tick_prev) / (now - t_prev) if now > t_prev else 0.0
        self._chart_last = (now, status["tick"])
        with self._lock:
            self.chart.append(
                [
                    status["sim_seconds"],
                    status["collisions"],
                    status["leaves"],
                    status["collisions_per_distance"],
                    round(rate, 1),
                    status["deadline_misses"],
                ]
            )

    def qtable(self, aid: int, data: bytes, known: bool = True) -> None:
        """Agent ``aid``'s ``qtable`` message. Kept only for an agent the monitor knows, with the
        run's own approach and number of states, one per agent: what forged ones can cost is
        bounded by the fleet's own tables."""
        if (
            not known or len(data) > 512 + 45 * self.n_states
        ):  # (larger than a table of this run: not decoded)
            self.rejected += 1
            return
        try:
            m = decode("qtable", data)
        except ProtocolError:
            self.rejected += 1
            return
        if m["approach"] != self.approach or m["states"] != self.n_states:
            self.rejected += 1
            return
        self.qtables[aid] = {
            "approach": m["approach"],
            "states": m["states"],
            "q": m["q"],
            "visits": m["visits"],
        }

    def frame(self, status: dict, reports: dict[int, dict], alive: set[int]) -> dict:
        """What the page shows now (called from the dashboard's thread)."""
        with self._lock:
            self._take_snapshot()
            snap = self._snap
            chart = list(self.chart)
        f = {
            "status": dict(status),
            "chart": chart,
            "alive": sorted(alive),
            "approach": self.approach,
            "states": self.n_states,
            "reports": {
                str(a): {"coverage": r["coverage"], "rss": r["rss"], "steps": r["steps"]}
                for a, r in reports.items()
            },
        }
        if snap is not None:
            obs = snap["obstacles"]
            f["world"] = {
                "tick": snap["tick"],
                "size": snap["size"],
                "agents": snap["agents"],
                "paused": bool(snap.get("paused")),
            }
            if "cargo" in snap:
                f["world"]["cargo"] = snap["cargo"]
            f["trails"] = {str(a): list(t) for a, t in self.trails.items()}
            f["obstacles"] = obs
            f["obstacles_version"] = [len(obs["id"]), obs["id"][-1] if obs["id"] else -1, *snap["size"]]
        return f

    def _take_snapshot(self) -> None:
        """Decode the stored snapshot if it is new, and extend the trails (the lock is held)."""
        data = self._snapshot
        if data is None:
            return
        try:
            snap = decode("snapshot", data)
            if snap["tick"] == self._tick:
                return
            check_snapshot(snap)
            ids = snap["agents"]["id"]
            xys = [(float(x), float(y)) for x, y in snap["agents"]["xy"]]
        except (ProtocolError, KeyError, TypeError, ValueError):
            self.rejected += 1  # a malformed snapshot: counted once, then forgotten
            self._snapshot = None
            return
        self._tick, self._snap = snap["tick"], snap
        for aid, xy in zip(ids, xys):
            self.trails.setdefault(aid, collections.deque(maxlen=TRAIL)).append(xy)
        for gone in set(self.trails) - set(ids):
            del self.trails[gone]


_COLOUR = re.compile(r"^#[0-9a-f]{6}$")
_AGENT_LISTS = ("id", "xy", "colour", "heading", "waiting", "colliding")
_OBSTACLE_LISTS = ("id", "xy", "r", "border")


def check_snapshot(snap: dict) -> None:
    """ValueError unless a snapshot is what a world sends: equal-length lists of agents and
    obstacles, finite positions, ids, colours as #rrggbb. The page draws only what passed here
    (and puts none of it into HTML)."""
    size, agents, obs = snap["size"], snap["agents"], snap["obstacles"]
    if len(size) != 2 or not all(0 < v <= 1e6 for v in size):
        raise ValueError("bad size")
    for part, names in ((agents, _AGENT_LISTS), (obs, _OBSTACLE_LISTS)):
        lists = [part[k] for k in names]
        if not all(isinstance(v, list) for v in lists) or len({len(v) for v in lists}) != 1:
            raise ValueError("lists of different lengths")
        for name in ("action", "reward", "misses"):
            if (
                part is agents
                and name in part
                and (not isinstance(part[name], list) or len(part[name]) != len(lists[0]))
            ):
                raise ValueError(f"bad {name}")
    for part in (agents, obs):
        if not all(type(a) is int for a in part["id"]):
            raise ValueError("bad id")
        for xy in part["xy"]:
            if len(xy) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in xy):
                raise ValueError("bad position")
    if not all(isinstance(c, str) and _COLOUR.match(c) for c in agents["colour"]):
        raise ValueError("bad colour")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (*agents["heading"], *obs["r"])):
        raise ValueError("bad number")
    if "cargo" in snap:
        check_cargo(snap["cargo"], len(agents["id"]))


def check_cargo(c: dict, n_agents: int) -> None:
    """ValueError unless a snapshot's ``cargo`` is what a world sends (fleet.baggage.cargo.view):
    stations with names as a scenario gives them (1-64 printable characters; the page draws
    them on its canvas, never into HTML), roles, finite places and radii, waiting counts;
    a task per agent; counts of bags."""
    st = c["stations"]
    lists = [st[k] for k in ("name", "role", "xy", "r", "waiting")]
    if (
        not all(isinstance(v, list) for v in lists)
        or len({len(v) for v in lists}) != 1
        or len(st["name"]) > 4096
    ):
        raise ValueError("bad stations")
    if not all(isinstance(n, str) and 0 < len(n) <= 64 and n.isprintable() for n in st["name"]) or not all(
        r in ("pickup", "dropoff") for r in st["role"]
    ):
        raise ValueError("bad station")
    for xy in st["xy"]:
        if (
            not isinstance(xy, list)
            or len(xy) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in xy)
        ):
            raise ValueError("bad station position")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in st["r"]) or not all(
        type(v) is int and v >= 0 for v in st["waiting"]
    ):
        raise ValueError("bad station figure")
    if (
        not isinstance(c["task"], list)
        or len(c["task"]) != n_agents
        or not all(t in (0, 1, 2) and type(t) is int for t in c["task"])
    ):
        raise ValueError("bad tasks")
    if not all(type(c[k]) is int and c[k] >= 0 for k in ("bags", "delivered")):
        raise ValueError("bad bag counts")
