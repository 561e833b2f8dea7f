"""Ghost carts: the layout's free-flow limit (issue 31, item 4).

Ghosts carry bags as carts do (the same ``Dispatch``: arrivals, the award, pick-up and drop)
and follow the route server's waypoints (``Guide``) exactly, at the carts' speed, through one
another: no obstacles, no collisions, no sensor, no learning. Their throughput is what the
layout would give with no interference, so ``1 - throughput / ghost throughput`` is what
congestion costs a fleet of the same size.

``free_flow_rate`` is the same limit on paper: a fleet of N carts with bags always waiting
completes a bag every mean cycle (the loaded leg from pickup to dropoff, then the empty leg
back to a pickup, along the routes) per cart, so it delivers N / cycle an hour, and never
more than the bags that arrive.

Pure and portable (+ - * / and sqrt only).
"""

from __future__ import annotations

import math

from fleet.baggage.lanes import Guide, Lanes
from fleet.baggage.tasks import Dispatch
from fleet.wire.scenario import Scenario

__all__ = [
    "GhostFleet",
    "free_flow_per_hour",
    "free_flow_rate",
]


class GhostFleet:
    """``n_carts`` ghosts of ``scenario``, starting at the depot's centre."""

    def __init__(
        self,
        scenario: Scenario,
        n_carts: int,
        speed: float = 1.0,
        tick_rate: float = 125.0,
        seed: int = 0,
        lanes: Lanes | None = None,
        allocation: str = "nearest",
    ) -> None:
        self.lanes = lanes or Lanes(scenario)
        self.speed, self.tick_rate = float(speed), float(tick_rate)
        self.dispatch = Dispatch(scenario, tick_rate, seed, carts=range(n_carts), allocation=allocation)
        self.guide = Guide(self.lanes, reach=self.speed / 2)
        x, y, _ = scenario.depot
        self.pos = {c: (x, y) for c in range(n_carts)}
        self.tick = 0
        self.distance = 0.0

    def step(self) -> None:
        """One tick: every ghost moves up to ``speed`` px towards its waypoint (landing on it if
        nearer), the idle ones answer the stations' calls (``fleet.wire.bids``), then the bags'
        tick (``Dispatch.step``)."""
        t, v = self.tick, self.speed
        for c in sorted(self.pos):
            x, y = self.pos[c]
            wx, wy = self.guide.waypoint(c, x, y, self.dispatch.goal(c), t)
            dx, dy = wx - x, wy - y
            d = math.sqrt(dx * dx + dy * dy)
            if d <= v:
                self.pos[c] = (wx, wy)
                self.distance += d
            else:
                self.pos[c] = (x + dx * v / d, y + dy * v / d)
                self.distance += v
        d, ids = self.dispatch, sorted(self.pos)
        d.answer_here(
            t, ids, [self.pos[c] for c in ids], [d.task[c] for c in ids]
        )  # the idle ghosts, as carts do
        d.step(t, self.pos)
        self.tick += 1

    def run(self, seconds: float) -> dict:
        """Run ``seconds`` simulated seconds; the bag figures (``Dispatch.figures``)."""
        for _ in range(int(round(seconds * self.tick_rate))):
            self.step()
        return self.dispatch.figures(self.tick, self.tick_rate)


def free_flow_rate(scenario: Scenario, lanes: Lanes | None = None) -> dict:
    """The limit's parts: {"arrivals": bags an hour over every pickup, "loaded_px": the mean
    loaded leg (each pickup to each of its dropoffs, by the pickups' rates and the weights),
    "empty_px": the mean empty leg (from that dropoff back to a pickup, by the pickups'
    rates), "cycle_px": their sum}. A leg runs along the route from one station's edge to the
    next's (a cart is at a station within its radius): the route's length less both radii.
    An upper bound on a cart's cycle where carts take the nearest bag (their empty legs are
    then shorter than the mean)."""
    lanes = lanes or Lanes(scenario)
    picks = scenario.pickups
    total = 0.0
    for p in picks:
        total += p.rate
    if total <= 0:
        return {"arrivals": 0.0, "loaded_px": 0.0, "empty_px": 0.0, "cycle_px": 0.0}
    loaded = empty = 0.0
    for p in picks:
        share = p.rate / total
        wsum = 0.0
        for _, w in p.weights:
            wsum += w
        for d, w in p.weights:
            f = share * w / wsum
            rd = scenario.station(d).radius
            loaded += f * (lanes.length(p.name, d) - p.radius - rd)
            back = 0.0
            for q in picks:
                back += q.rate / total * (lanes.length(d, q.name) - rd - q.radius)
            empty += f * back
    return {"arrivals": total, "cycle_px": loaded + empty, "loaded_px": loaded, "empty_px": empty}


def free_flow_per_hour(
    scenario: Scenario,
    n_carts: int,
    speed: float,
    tick_rate: float,
    lanes: Lanes | None = None,
    saturated: bool = False,
) -> float:
    """The free-flow limit in bags per hour: min(arrivals, n_carts * 3600 s / the mean cycle's
    time at ``speed`` px per tick and ``tick_rate`` ticks per second); ``saturated``: the
    fleet's rate alone (bags always waiting)."""
    f = free_flow_rate(scenario, lanes)
    if f["cycle_px"] <= 0:
        return f["arrivals"]
    cycle_s = f["cycle_px"] / speed / tick_rate
    fleet = n_carts * 3600.0 / cycle_s
    return fleet if saturated else min(f["arrivals"], fleet)
