"""A cart's side of the stations' contract net (docs/protocol.md, "Bags: the contract net").
Pure and lean (stdlib only: the agent process).

The cart keeps each pickup station's latest call and, when its scan says it is idle, answers
the nearest call of that scan's tick (``fleet.wire.bids.nearest_call``) on its act.
"""

from __future__ import annotations

from fleet.wire.bids import IDLE, nearest_call

__all__ = [
    "CallBoard",
    "MOST_STATIONS",
]

#: The most stations a cart keeps calls of (a scenario has a few dozen at most: more is forged).
MOST_STATIONS = 256


class CallBoard:
    """The latest call of each pickup station, as a cart heard them."""

    def __init__(self) -> None:
        self.calls: dict[
            int, tuple[int, int, int, float, float]
        ] = {}  # station -> (tick, station, bag, x, y)

    def hear(self, m: dict) -> bool:
        """Keep a decoded ``call``; False (refused) past MOST_STATIONS stations."""
        if len(self.calls) >= MOST_STATIONS and m["s"] not in self.calls:
            return False
        self.calls[m["s"]] = (m["t"], m["s"], m["bag"], m["x"], m["y"])
        return True

    def answer(self, job, pose, t: int) -> dict | None:
        """The act's ``bid`` field for a scan of tick ``t`` with task ``job`` at ``pose``
        ([x, y, heading]): the nearest call of tick t, or None (busy, no pose, no call)."""
        if job != IDLE or pose is None:
            return None
        b = nearest_call(pose[0], pose[1], sorted(c[1:] for c in self.calls.values() if c[0] == t))
        return None if b is None else {"bid": [b[0], b[1], b[2]]}

    def answers(self, ids: list, jobs: list, poses: list, t: int) -> list:
        """A learner host's ``bid`` field: [id, station, bag, squared distance] of each of its
        carts ``ids`` (with their tasks ``jobs`` and ``poses``, in that order) that answers a call
        of tick ``t``, as ``answer`` decides for one cart."""
        out = []
        for aid, job, pose in zip(ids, jobs, poses):
            a = self.answer(job, pose, t)
            if a is not None:
                out.append([aid, *a["bid"]])
        return out
