"""The dashboard's view model: what the page shows, as plain data. Pure (no Zenoh, no aiohttp).

The monitor process stores the latest world snapshot here as it arrives (bytes, decoded only
when a page asks for a frame), adds a chart point on every flush and keeps the Q-tables agents
sent; the dashboard's thread asks for ``frame()``. A malformed snapshot is counted once and
forgotten.
"""

from __future__ import annotations

import collections
import threading
import time

from fleet.wire.drawable import check_snapshot
from fleet.wire.errors import ProtocolError
from fleet.wire.messages import decode

__all__ = ["CHART", "TRAIL", "WATCH_IDLE_S", "DashboardView", "Watch"]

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
                    status.get("contacts", 0),
                    status.get("stuck_seconds", 0.0),
                    status.get("deadlocks", 0),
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
