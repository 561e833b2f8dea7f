"""Bags and the carts that carry them (issue 31, item 2): arrivals, the award, pick-up, drop.

Pure and I/O-free, the same rule for every transport. One tick of a scenario's tasks::

    events = dispatch.step(tick, positions)   # positions: cart id -> (x, y), after the world's step

in this order: **arrivals** (each pickup, a Bernoulli trial per tick with p = rate / 3600 /
tick_rate: the discrete-time Poisson process, drawn from the run's own stream, and the
dropoff drawn by the station's weights), then **pick-ups and drops** (a cart whose centre is
within a station's radius: its bag is loaded at its pickup, delivered at its dropoff), then
the **award**, then the **calls**. The award, by ``allocation``:

- ``nearest`` (the default: the contract net of docs/protocol.md, "Bags"): after each tick,
  every pickup with bags waiting calls its oldest one (``calls``); each idle cart that decides
  next tick answers the call nearest to it with its squared distance (``fleet.wire.bids``,
  heard here by ``hear``), and at the end of that tick each station gives its bag to the
  lowest answer, ties by the lower cart id. A station awards one bag a tick; a call nobody
  answered stays open.
- ``mediator``: one allocator with the overview, the mediator process (``fleet.wire.bids.assign``):
  after each tick the world posts a **board** (``board``: the oldest waiting bags, as many as
  there are idle carts, and every idle cart with its position); the mediator gives each bag,
  oldest first, to the idle cart nearest its pickup, ties by the lower id, and its assignment
  (``hear_assign``) is taken at the end of the next tick, where a bag still waiting goes to a
  cart still idle and in the world (anything else is refused and counted). Runners that carry
  the mediator in process compute the same assignment (``answer_here``).

A cart is idle (its goal: the depot), on its way to a pickup (its bag awarded), or loaded (on
its way to the bag's dropoff). A cart that leaves the world and is put back keeps its task, as
does a cart whose learner process is restarted (the world keeps the cart). A cart that leaves
the fleet for good (``drop_cart``: the world dropped it) gives its bag back: the bag goes to
the front of its pickup's queue, loaded or not (our choice: a bag is never lost, it goes back
to where it came from), to be awarded again, and the figures count it once as ``reassigned``.

Only exactly rounded operations on the simulation's path (+ - * /, no libm): uniform draws
compared with p and with the weights' running sums.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fleet.wire.bids import IDLE, LOADED, TO_PICKUP, answers, assign
from fleet.wire.scenario import Scenario
from fleet.wire.world_config import ALLOCATIONS

__all__ = ["ALLOCATIONS", "IDLE", "LOADED", "STREAM_BAGS", "TO_PICKUP", "Bag", "Dispatch", "TaskEvents"]
#: The world's random stream of bag arrivals (the obstacles' and the agents' are others).
STREAM_BAGS = 7


@dataclass
class Bag:
    """One bag: where it appeared and where it goes, and when each thing happened (ticks)."""

    id: int
    pickup: str
    dropoff: str
    arrived: int
    cart: int | None = None
    awarded: int | None = None
    loaded: int | None = None
    delivered: int | None = None
    reassigned: int = 0


@dataclass
class TaskEvents:
    """What happened to bags in one tick (ids)."""

    tick: int
    arrived: list[int] = field(default_factory=list)
    awarded: list[tuple[int, int]] = field(default_factory=list)  # (bag, cart)
    loaded: list[int] = field(default_factory=list)
    delivered: list[int] = field(default_factory=list)


class Dispatch:
    """The bags of a scenario and the tasks of its carts. ``carts``: the cart ids (more may
    come with ``add_cart``)."""

    def __init__(
        self, scenario: Scenario, tick_rate: float, seed: int, carts=(), allocation: str = "nearest"
    ) -> None:
        if allocation not in ALLOCATIONS:
            raise ValueError(f"allocation must be one of {', '.join(ALLOCATIONS)}, got {allocation!r}")
        self.scenario = scenario
        self.allocation = allocation
        #: each pickup's index in the scenario's stations (its key: ``station/<index>/call``)
        self.index = {s.name: k for k, s in enumerate(scenario.stations)}
        self.pickups = scenario.pickups
        self.where = {s.name: (s.x, s.y, s.radius) for s in scenario.stations}
        self.p = [s.rate / 3600.0 / tick_rate for s in self.pickups]
        self.cum = []  # each pickup's dropoffs and the running sums of their weights, over the total
        for s in self.pickups:
            total, run, out = 0.0, 0.0, []
            for _, w in s.weights:
                total += w
            for name, w in s.weights:
                run += w
                out.append((run / total, name))
            self.cum.append(out)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, STREAM_BAGS]))
        self.bags: list[Bag] = []
        self.queue: dict[str, deque[int]] = {s.name: deque() for s in self.pickups}
        self.task: dict[int, int] = {}
        self.bag_of: dict[int, int | None] = {}
        self.busy_ticks = 0  # cart-ticks spent on a bag (to its pickup or loaded)
        self.cart_ticks = 0  # cart-ticks in all
        #: the open calls, (station index, bag, x, y), made after the last tick for the next one
        self.calls: list[tuple[int, int, float, float]] = []
        self.call_tick = 0  # the tick whose answers the calls take (the next one's)
        self.heard: dict[int, tuple[float, int]] = {}  # bag -> the lowest (distance, cart) so far
        self.answers = 0  # answers taken
        self.refused = 0  # answers refused (not an open call, not an idle cart, another tick)
        #: the mediator's board after the last tick: (bags [(bag, x, y)], carts [(id, x, y)]),
        #: assigned at the end of tick ``board_tick``; the assignment heard for it
        self.board: tuple[list, list] = ([], [])
        self.board_tick = 0
        self.assigned: list[tuple[int, int]] | None = None
        self.assignments = 0  # (bag, cart) pairs of the mediator taken
        self.refused_assignments = 0  # pairs refused (the bag not waiting, the cart not idle or gone, twice)
        for c in carts:
            self.add_cart(c)

    # ------------------------------------------------------------------ carts
    def add_cart(self, cart: int) -> None:
        self.task.setdefault(cart, IDLE)
        self.bag_of.setdefault(cart, None)

    def drop_cart(self, cart: int) -> None:
        """Cart ``cart`` is gone: its bag (if any) goes back to the front of its pickup's queue."""
        b = self.bag_of.pop(cart, None)
        self.task.pop(cart, None)
        if b is not None:
            bag = self.bags[b]
            bag.cart = bag.awarded = bag.loaded = None
            bag.reassigned += 1
            self.queue[bag.pickup].appendleft(b)

    def goal(self, cart: int) -> str:
        """Where cart ``cart`` is going: its bag's pickup, its bag's dropoff, or the depot."""
        t = self.task.get(cart, IDLE)
        if t == IDLE:
            return "depot"
        bag = self.bags[self.bag_of[cart]]
        return bag.pickup if t == TO_PICKUP else bag.dropoff

    # ------------------------------------------------------------------ the contract net
    def hear(self, tick: int, cart: int, station: int, bag: int, d: float) -> bool:
        """Cart ``cart``'s answer in tick ``tick`` to station ``station``'s call for ``bag``,
        its squared distance ``d``; False (refused, counted) unless it answers an open call of
        this tick and the cart is idle."""
        if (
            tick != self.call_tick
            or self.task.get(cart, -1) != IDLE
            or not d >= 0.0
            or not any(s == station and b == bag for s, b, _, _ in self.calls)
        ):
            self.refused += 1
            return False
        self.answers += 1
        best = self.heard.get(bag)
        if best is None or (d, cart) < best:
            self.heard[bag] = (d, cart)
        return True

    def answer_here(self, tick: int, ids: list[int], poses, tasks) -> None:
        """Every idle cart's answer to this tick's calls, computed here as its own process would
        (``fleet.wire.bids.answers``), or the mediator's assignment on the board, as the mediator
        process would send it (``fleet.wire.bids.assign``), for runners that carry every cart
        (and the mediator) in one process."""
        if self.allocation == "nearest" and self.call_tick == tick:
            for aid, k, bag, d in answers(self.calls, ids, poses, tasks):
                self.hear(tick, aid, k, bag, d)
        elif self.allocation == "mediator" and self.board_tick == tick:
            self.hear_assign(tick, assign(*self.board))

    def hear_assign(self, tick: int, pairs) -> bool:
        """The mediator's assignment on the board of the tick before ``tick``, [(bag, cart), ...],
        to take at the end of ``tick``; False (refused, counted) for another tick's board."""
        if self.allocation != "mediator" or tick != self.board_tick:
            self.refused_assignments += len(pairs)
            return False
        self.assigned = [(int(b), int(c)) for b, c in pairs]
        return True

    # ------------------------------------------------------------------ a tick
    def step(self, tick: int, positions: dict) -> TaskEvents:
        ev = TaskEvents(tick)
        self._arrivals(tick, ev)
        self._stations(tick, positions, ev)
        if self.allocation == "nearest":
            self._award_answers(tick, positions, ev)
            self._call(tick)
        else:
            self._award_assigned(tick, positions, ev)
            self._post(tick, positions)
        busy = 0
        for c in positions:
            if self.task.get(c, IDLE) != IDLE:
                busy += 1
        self.busy_ticks += busy
        self.cart_ticks += len(positions)
        return ev

    def _arrivals(self, tick: int, ev: TaskEvents) -> None:
        if not self.pickups:
            return
        u = self.rng.random(2 * len(self.pickups)).tolist()  # (a trial and a destination each, every tick)
        for k, s in enumerate(self.pickups):
            if u[2 * k] < self.p[k]:
                v = u[2 * k + 1]
                dest = next((name for c, name in self.cum[k] if v < c), self.cum[k][-1][1])
                b = Bag(len(self.bags), s.name, dest, tick)
                self.bags.append(b)
                self.queue[s.name].append(b.id)
                ev.arrived.append(b.id)

    def _at(self, pos, station: str) -> bool:
        x, y, r = self.where[station]
        dx, dy = pos[0] - x, pos[1] - y
        return dx * dx + dy * dy <= r * r

    def _stations(self, tick: int, positions: dict, ev: TaskEvents) -> None:
        for c in sorted(positions):
            t = self.task.get(c, IDLE)
            if t == IDLE:
                continue
            bag = self.bags[self.bag_of[c]]
            if t == TO_PICKUP and self._at(positions[c], bag.pickup):
                bag.loaded = tick
                self.task[c] = LOADED
                ev.loaded.append(bag.id)
            elif t == LOADED and self._at(positions[c], bag.dropoff):
                bag.delivered = tick
                self.task[c], self.bag_of[c] = IDLE, None
                ev.delivered.append(bag.id)

    def _give(self, tick: int, b: int, cart: int, ev: TaskEvents) -> None:
        bag = self.bags[b]
        self.queue[bag.pickup].remove(b)
        bag.cart, bag.awarded = cart, tick
        self.task[cart], self.bag_of[cart] = TO_PICKUP, b
        ev.awarded.append((b, cart))

    def _award_answers(self, tick: int, positions: dict, ev: TaskEvents) -> None:
        """Each open call's bag to its lowest answer (the cart still idle and in the world)."""
        heard, self.heard = self.heard, {}
        for _, b, _, _ in self.calls:
            best = heard.get(b)
            if best is None:
                continue
            cart = best[1]
            if cart in positions and self.task.get(cart, -1) == IDLE and b in self.queue[self.bags[b].pickup]:
                self._give(tick, b, cart, ev)

    def _call(self, tick: int) -> None:
        """The next tick's calls: each pickup's oldest waiting bag (the front of its queue)."""
        self.calls = [(self.index[s.name], q[0], s.x, s.y) for s in self.pickups if (q := self.queue[s.name])]
        self.call_tick = tick + 1

    def _award_assigned(self, tick: int, positions: dict, ev: TaskEvents) -> None:
        """The mediator's assignment heard for this tick: each bag still waiting to its cart if
        that cart is still idle and in the world (and given no other bag)."""
        pairs, self.assigned = self.assigned, None
        if tick != self.board_tick or not pairs:
            return
        for b, cart in pairs:
            if (
                cart in positions
                and self.task.get(cart, -1) == IDLE
                and 0 <= b < len(self.bags)
                and b in self.queue[self.bags[b].pickup]
            ):
                self._give(tick, b, cart, ev)
                self.assignments += 1
            else:
                self.refused_assignments += 1

    def _post(self, tick: int, positions: dict) -> None:
        """The board for the mediator after this tick: the oldest waiting bags (as many as there
        are idle carts: the rest would get none) and every idle cart, ascending id."""
        carts = [(c, *positions[c]) for c in sorted(positions) if self.task.get(c, IDLE) == IDLE]
        bags = []
        if carts:
            oldest = sorted((self.bags[b].arrived, b) for q in self.queue.values() for b in q)[: len(carts)]
            bags = [(b, *self.where[self.bags[b].pickup][:2]) for _, b in oldest]
        self.board, self.board_tick = (bags, carts), tick + 1

    # ------------------------------------------------------------------ checkpoints
    def to_state(self) -> dict:
        """Every bag, queue and task, the counters and the arrivals' stream, as plain data."""
        s = self.rng.bit_generator.state
        return {
            "bags": [
                [b.id, b.pickup, b.dropoff, b.arrived, b.cart, b.awarded, b.loaded, b.delivered, b.reassigned]
                for b in self.bags
            ],
            "queue": {k: list(q) for k, q in self.queue.items()},
            "task": [[c, t, self.bag_of.get(c)] for c, t in sorted(self.task.items())],
            "busy": self.busy_ticks,
            "carts": self.cart_ticks,
            "calls": [[s, b] for s, b, _, _ in self.calls],
            "call_tick": self.call_tick,
            "answers": [self.answers, self.refused],
            "board": [
                [list(x) for x in self.board[0]],
                [list(x) for x in self.board[1]],
                self.board_tick,
                self.assignments,
                self.refused_assignments,
            ],
            # (the generator's 128-bit words as text: msgpack carries 64 bits at most)
            "rng": [
                str(s["state"]["state"]),
                str(s["state"]["inc"]),
                int(s["has_uint32"]),
                int(s["uinteger"]),
            ],
        }

    def restore(self, st: dict) -> None:
        """Go on from ``to_state``'s output; ValueError if it does not fit this scenario."""
        try:
            bags = [
                Bag(
                    int(i),
                    str(p),
                    str(q),
                    int(a),
                    *(None if v is None else int(v) for v in rest[:4]),
                    int(rest[4]),
                )
                for i, p, q, a, *rest in st["bags"]
            ]
            if any(
                b.id != k or b.pickup not in self.queue or b.dropoff not in self.where
                for k, b in enumerate(bags)
            ):
                raise ValueError("bags that do not fit this scenario")
            queue = {k: deque(int(b) for b in st["queue"].get(k, ())) for k in self.queue}
            if any(not 0 <= b < len(bags) for q in queue.values() for b in q):
                raise ValueError("a queue of bags that are not there")
            task = {int(c): int(t) for c, t, _ in st["task"]}
            bag_of = {int(c): None if b is None else int(b) for c, _, b in st["task"]}
            state, inc, has, u = st["rng"]
            rng = {
                "bit_generator": "PCG64",
                "state": {"state": int(state), "inc": int(inc)},
                "has_uint32": int(has),
                "uinteger": int(u),
            }
            busy, carts = int(st["busy"]), int(st["carts"])
            at = {self.index[s.name]: (s.x, s.y) for s in self.pickups}
            calls = [(int(s), int(b), *at[int(s)]) for s, b in st.get("calls", ())]
            if any(not 0 <= b < len(bags) for _, b, _, _ in calls):
                raise ValueError("calls for bags that are not there")
            call_tick = int(st.get("call_tick", 0))
            answers, refused = (int(x) for x in st.get("answers", (0, 0)))
            bb, bc, board_tick, assignments, refused_assignments = st.get("board", ([], [], 0, 0, 0))
            board = (
                [(int(b), float(x), float(y)) for b, x, y in bb],
                [(int(c), float(x), float(y)) for c, x, y in bc],
            )
            if any(not 0 <= b < len(bags) for b, _, _ in board[0]):
                raise ValueError("bags on the board that are not there")
            board_tick, assignments, refused_assignments = (
                int(board_tick),
                int(assignments),
                int(refused_assignments),
            )
        except (KeyError, TypeError, IndexError, AttributeError, ValueError) as e:
            if isinstance(e, ValueError) and str(e).startswith(("bags", "a queue", "calls")):
                raise
            raise ValueError(f"not the bags of a world checkpoint: {type(e).__name__}") from None
        self.rng.bit_generator.state = rng
        self.bags, self.queue, self.task, self.bag_of = bags, queue, task, bag_of
        self.busy_ticks, self.cart_ticks = busy, carts
        self.calls, self.call_tick, self.heard = calls, call_tick, {}
        self.answers, self.refused = answers, refused
        self.board, self.board_tick, self.assigned = board, board_tick, None
        self.assignments, self.refused_assignments = assignments, refused_assignments

    # ------------------------------------------------------------------ measures
    def waiting(self) -> int:
        """Bags that have appeared and are not yet on a cart."""
        return sum(len(q) for q in self.queue.values())  # portable: integers

    def delivered(self) -> list[Bag]:
        return [b for b in self.bags if b.delivered is not None]

    def figures(self, ticks: int, tick_rate: float) -> dict:
        """The run's bag figures: delivered, per hour, delivery times (arrival to drop, s: p50,
        p95), waiting at the end, cart utilisation (busy cart-ticks over all), reassigned."""
        done = self.delivered()
        times = sorted((b.delivered - b.arrived) / tick_rate for b in done)
        hours = ticks / tick_rate / 3600.0
        return {
            "bags": len(self.bags),
            "delivered": len(done),
            "per_hour": round(len(done) / hours, 3) if hours > 0 else 0.0,
            "delivery_s": {"p50": _quantile(times, 0.5), "p95": _quantile(times, 0.95)},
            "waiting": self.waiting(),
            "utilisation": round(self.busy_ticks / self.cart_ticks, 4) if self.cart_ticks else 0.0,
            "reassigned": sum(b.reassigned for b in self.bags),  # portable: integers
            "answers": self.answers,
            "refused_answers": self.refused,
            "assignments": self.assignments,
            "refused_assignments": self.refused_assignments,
        }


def _quantile(sorted_values: list[float], q: float) -> float | None:
    """The nearest-rank quantile (None of nothing): no interpolation, so no rounding to argue over."""
    if not sorted_values:
        return None
    k = max(0, min(len(sorted_values) - 1, -(-int(q * 1000) * len(sorted_values) // 1000) - 1))
    return round(sorted_values[k], 3)
