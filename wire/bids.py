"""The contract net's rule for bags (docs/protocol.md, "Bags: the contract net"): what an idle
cart answers the stations' calls with. Stdlib only, the same code in the cart's process, in
process and for the ghosts, so that a run's awards (and its digest) are the same on every
transport.

A **call** is one pickup station's announcement of its oldest waiting bag:
``(station, bag, x, y)``, the station's index in the scenario's list, the bag's id, and the
station's centre. An idle cart answers the call nearest to it, once per decision, with its
squared straight-line distance to that station's centre (exactly rounded: + - *); among equal
distances, the first call in the stations' order. The station gives its bag to the lowest
answer, ties by the lower cart id (``fleet.baggage.tasks.Dispatch``).

With ``--allocation mediator`` the mediator process assigns instead (``assign``): the world
posts a **board** after each tick (the oldest waiting bags, as many as there are idle carts,
each with its pickup's centre, and every idle cart with its position), and the mediator gives
each bag, oldest first, to the idle cart nearest its pickup.
"""

from __future__ import annotations

__all__ = [
    "IDLE",
    "LOADED",
    "TO_PICKUP",
    "answers",
    "assign",
    "nearest_call",
]

#: A cart's task, as the world tells it in each scan (``job``): idle (it bids), on its way to
#: its bag's pickup, loaded (on its way to the bag's dropoff).
IDLE, TO_PICKUP, LOADED = 0, 1, 2


def nearest_call(x: float, y: float, calls) -> tuple[int, int, float] | None:
    """(station, bag, squared distance) of the call nearest (x, y), or None without calls."""
    best = None
    for s, bag, cx, cy in calls:
        dx, dy = cx - x, cy - y
        d = dx * dx + dy * dy
        if best is None or d < best[2]:
            best = (int(s), int(bag), d)
    return best


def answers(calls, ids, poses, tasks) -> list[tuple[int, int, int, float]]:
    """Every idle cart's answer, (cart, station, bag, squared distance), for the carts ``ids``
    at ``poses`` ([x, y, ...] each) with ``tasks`` (``job`` each), in ``ids``' order: what the
    cart processes would send, for runners that carry every cart in one process."""
    out = []
    if not calls:
        return out
    for aid, p, k in zip(ids, poses, tasks):
        if k == IDLE:
            b = nearest_call(p[0], p[1], calls)
            if b is not None:
                out.append((aid, *b))
    return out


def assign(bags, carts) -> list[tuple[int, int]]:
    """The mediator's rule on a board: every bag of ``bags`` ((bag, x, y) of its pickup's
    centre, oldest first), in that order, to the nearest cart of ``carts`` ((id, x, y), ascending
    id) not yet given one, by squared distance (exactly rounded: + - *), the lower id of equals;
    [(bag, cart), ...] in the bags' order, until the carts run out."""
    free = [(int(c), cx, cy) for c, cx, cy in carts]
    out = []
    for bag, x, y in bags:
        if not free:
            break
        best, best_d = 0, 0.0
        for k, (_, cx, cy) in enumerate(free):  # (ascending id: the first of equals wins)
            d = (cx - x) * (cx - x) + (cy - y) * (cy - y)
            if k == 0 or d < best_d:
                best, best_d = k, d
        out.append((int(bag), free.pop(best)[0]))
    return out
