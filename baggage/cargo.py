"""A scenario's bags in the world (issue 31): the dispatch and the route server, stepped with
the world. Pure and I/O-free; ``World`` holds one when its config has a scenario with stations.

Each tick, after the world has moved every agent (``World.step``), ``step`` runs the dispatch
(``fleet.baggage.tasks.Dispatch``: arrivals, pick-ups and drops, the award) on the carts'
positions. Each scan (``World.sense``) then carries, for every deciding cart, its **goal
reading**: the bearing (degrees, clockwise from its heading, as the scan's) and the distance
of its next waypoint on the shortest lane route to its goal (``fleet.baggage.lanes.Guide``: the
fleet manager's route server; the cart is told one point, never the map). The goal is the
bag's pickup, then its dropoff, and the depot when the cart is idle.

Only exactly rounded operations (+ - * /, sqrt, floor; the portable arctangent of
``fleet.wire.arith``): the same bags and readings on every machine.
"""

from __future__ import annotations

import hashlib
import struct

from fleet.baggage.lanes import Guide, Lanes
from fleet.baggage.tasks import Dispatch
from fleet.rules.geometry import reading
from fleet.wire.scenario import Scenario

__all__ = [
    "Cargo",
]


class Cargo:
    """The bags, tasks and routes of one run's carts (the world's agents)."""

    def __init__(
        self, scenario: Scenario, tick_rate: float, seed: int, carts=(), allocation: str = "nearest"
    ) -> None:
        self.scenario = scenario
        self.lanes = Lanes(scenario)
        self.guide = Guide(self.lanes)
        self.dispatch = Dispatch(scenario, tick_rate, seed, carts, allocation)
        self.tick_rate = tick_rate

    def add_cart(self, cart: int) -> None:
        self.dispatch.add_cart(cart)

    def drop_cart(self, cart: int) -> None:
        self.dispatch.drop_cart(cart)
        self.guide.forget(cart)

    def step(self, tick: int, ids: list[int], xy) -> object:
        """The dispatch's tick on the carts' positions (``xy``: rows of x, y in ``ids``' order)."""
        return self.dispatch.step(tick, {aid: (float(p[0]), float(p[1])) for aid, p in zip(ids, xy.tolist())})

    @property
    def calls(self) -> list:
        """The stations' open calls, (station index, bag, x, y), for tick ``call_tick``."""
        return self.dispatch.calls

    @property
    def call_tick(self) -> int:
        return self.dispatch.call_tick

    def hear(self, tick: int, cart: int, station: int, bag: int, d: float) -> bool:
        """A cart's answer to a call (``Dispatch.hear``)."""
        return self.dispatch.hear(tick, cart, station, bag, d)

    def answer_here(self, tick: int, ids: list[int], poses, tasks) -> None:
        """For runners that carry every cart in one process (in process, the envs): each idle
        deciding cart's answer to this tick's calls, as its own process would send it
        (``fleet.wire.bids``): ``ids``, ``poses`` and ``tasks`` of a tick's Sensing."""
        self.dispatch.answer_here(tick, ids, poses, tasks)

    def tasks(self, ids: list[int]) -> list[int]:
        """Each cart's task (0 idle, 1 to a pickup, 2 loaded), in ``ids``' order: the scan's ``job``."""
        task = self.dispatch.task
        return [task.get(a, 0) for a in ids]

    def readings(self, tick: int, ids: list[int], xy, heading_deg) -> list[list[float]]:
        """Each cart's goal reading, [bearing, distance] of its next waypoint, in ``ids``' order."""
        out, goal, way = [], self.dispatch.goal, self.guide.waypoint
        for aid, (x, y), h in zip(ids, xy.tolist(), heading_deg.tolist()):
            wx, wy = way(aid, x, y, goal(aid), tick)
            dx, dy = wx - x, wy - y
            out.append(reading(dx, dy, h))
        return out

    def digest_bytes(self) -> bytes:
        """Canonical bytes of every bag and every cart's task, for the run's digest."""
        h = hashlib.sha256(b"fleet-cargo-v1")
        for b in self.dispatch.bags:
            h.update(struct.pack("<q", b.id) + b.pickup.encode() + b"\0" + b.dropoff.encode() + b"\0")
            for v in (b.arrived, b.cart, b.awarded, b.loaded, b.delivered, b.reassigned):
                h.update(struct.pack("<q", -1 if v is None else v))
        for c in sorted(self.dispatch.task):
            bag = self.dispatch.bag_of.get(c)
            h.update(struct.pack("<qqq", c, self.dispatch.task[c], -1 if bag is None else bag))
        return h.digest()

    def to_state(self) -> dict:
        """Everything a restarted world needs to go on with the same bags (plain data)."""
        return {"dispatch": self.dispatch.to_state(), "guide": self.guide.to_state()}

    def restore(self, st: dict) -> None:
        """Go on from ``to_state``'s output (ValueError if it does not fit)."""
        if (
            not isinstance(st, dict)
            or not isinstance(st.get("dispatch"), dict)
            or not isinstance(st.get("guide"), dict)
        ):
            raise ValueError("not the bags of a world checkpoint")
        self.dispatch.restore(st["dispatch"])
        self.guide.restore(st["guide"])

    def view(self, ids: list[int]) -> dict:
        """What a viewer draws of the bags (the snapshot's ``cargo``): each station with its bags
        waiting, each cart's task (0 idle, 1 to a pickup, 2 loaded) in ``ids``' order, and the
        bags so far."""
        d = self.dispatch
        st = self.scenario.stations
        return {
            "stations": {
                "name": [s.name for s in st],
                "role": [s.role for s in st],
                "xy": [[s.x, s.y] for s in st],
                "r": [s.radius for s in st],
                "waiting": [len(d.queue[s.name]) if s.name in d.queue else 0 for s in st],
            },
            "task": [d.task.get(a, 0) for a in ids],
            "bags": len(d.bags),
            "delivered": sum(1 for b in d.bags if b.delivered is not None),
        }  # portable: integers

    def figures(self, ticks: int) -> dict:
        """The summary's ``bags``: the dispatch's figures and the route server's re-routes."""
        return {**self.dispatch.figures(ticks, self.tick_rate), "reroutes": self.guide.reroutes}
