"""Jams: stuck carts and deadlocks, tick by tick (issue 47, item 5). Pure and I/O-free (numpy
only): ``World.step`` feeds its ``Jams`` once a tick and lists what it says in the tick's events.

The figures (docs/formats.md, "Contacts, stuck carts and deadlocks")
--------------------------------------------------------------------
**Contact.** A cart-step whose move was cancelled (``contact = "block"``: blocked by a cart, an
obstacle, a wall or the border; ``TickEvents.blocked``). None under ``"pass"``.

**Stuck.** A cart *with a task* (a scenario's cart on its way to a pickup or loaded) that has not
moved for more than ``stuck_s`` seconds. Each cart's ``still`` counts the ticks in a row it had
a task and did not move (a tick it moved, or had no task, sets it back to 0: a cart waiting idle
at the depot is not stuck, nor is one the tick it is given a bag); the cart is stuck in a tick
when ``still > floor(stuck_s * tick_rate)`` (the same as ``still / tick_rate > stuck_s`` for a
whole ``still``). Stuck cart-seconds: stuck cart-ticks / tick_rate, the time past the first
``stuck_s`` of each stall. Under ``"pass"`` too (a cart that keeps waiting).

**The jam set** of a tick: the largest set of carts blocked by carts in which every member is
blocked by another member. From the tick's pairs (src, dst), src's move cancelled because it
would overlap cart dst (``fleet.world.contact.Settlement``), it is found by pruning: start with
every src, and drop, again and again, the carts none of whose blockers is still in the set. What
stays is every cart whose chain of blockers leads into a cycle: two carts head-on, a ring, and
the queues behind them; a queue behind a leader blocked by a wall, an obstacle or the border
(not by a cart) drops out to its last cart. A cart that did not try to move in a tick (a Wait)
is blocked by nothing in it, so it is no member that tick.

**Deadlock.** Each cart's ``jammed`` counts the ticks in a row it was in the jam set; a cart is
deadlocked in a tick when ``jammed > floor(stuck_s * tick_rate)``. A deadlock is a connected
group of deadlocked carts (by the tick's pairs among them), counted once, in the tick it first
qualifies: a group holding a cart that was deadlocked the tick before (``jammed`` past the
threshold by more than one) is a deadlock already counted, however it grew or merged.
Deadlocked cart-seconds: deadlocked cart-ticks / tick_rate.

**Order.** Every step is a comparison or an OR over all carts at once and the counts are of sets,
so permuting the carts permutes the lists and leaves the counts as they are; the counters are
whole numbers (the one product, ``stuck_s * tick_rate``, is exactly rounded). The counters live
in the world's per-agent arrays (``still``, ``jammed``: fleet.world.state.AGENT_ARRAYS, not in
the digest), so they follow the carts' slots as carts come and go, and a world's checkpoint
carries them.

**Cost.** Nothing to do in a tick without tasks and without a blocked pair, once the counters
are 0 (the paper's world: one test a tick); otherwise a few passes over the carts' arrays, and
the pruning's rounds (as many as the longest queue) over the pairs alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["JamTick", "Jams", "jam_set", "groups"]

_NONE = np.zeros(0, np.int64)
_NONE.flags.writeable = False


@dataclass(eq=False)
class JamTick:
    """What one tick's ``Jams.step`` found, by slot (ascending)."""

    #: carts with a task that have not moved for more than stuck_s
    stuck: np.ndarray
    #: carts deadlocked this tick (in the jam set for more than stuck_s)
    deadlocked: np.ndarray
    #: deadlocks that first qualified this tick
    new: int = 0


#: The tick with nothing to say.
_QUIET = JamTick(_NONE, _NONE, 0)


def jam_set(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Whether each of ``n`` carts is in the jam set of the pairs (src[k] blocked by dst[k]):
    the largest set in which every member is blocked by another member (the module docstring)."""
    inside = np.zeros(n, bool)
    if not len(src):
        return inside
    inside[src] = True
    while True:
        # the pairs whose blocker is still in: their src stays; only those pairs matter next round
        keep = inside[dst]
        if keep.all():
            return inside
        src, dst = src[keep], dst[keep]
        now = np.zeros(n, bool)
        now[src] = True
        if (now == inside).all():
            return inside
        inside = now


def groups(n: int, members: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Each cart's group among ``members`` (a bool mask of ``n`` carts), connected by the pairs
    between members (either way): the least slot of its group (-1 outside ``members``). The
    least slot, by min-label rounds with pointer jumping: independent of the pairs' order."""
    label = np.where(members, np.arange(n), -1)
    both = members[src] & members[dst]
    a, b = src[both], dst[both]
    if not len(a):
        return label
    while True:
        now = label.copy()
        np.minimum.at(now, a, label[b])
        np.minimum.at(now, b, label[a])
        at = members.nonzero()[0]
        now[at] = now[now[at]]  # (each label is a member's slot: jump to its label)
        if (now == label).all():
            return label
        label = now


class Jams:
    """Stuck carts and deadlocks, from each tick's moves, tasks and blocked pairs (the module
    docstring); ``stuck_s`` seconds at ``tick_rate`` ticks a second."""

    def __init__(self, stuck_s: float, tick_rate: float) -> None:
        if not (math.isfinite(stuck_s) and stuck_s > 0 and math.isfinite(tick_rate) and tick_rate > 0):
            raise ValueError(
                f"stuck_s and tick_rate must be positive and finite, got {stuck_s!r}, {tick_rate!r}"
            )
        #: a cart is stuck (deadlocked) once its counter is past this many ticks
        self.limit = int(math.floor(stuck_s * tick_rate))
        self.stuck_s, self.tick_rate = float(stuck_s), float(tick_rate)
        # whether some counter may be non-zero (else a quiet tick has nothing to clear)
        self._still, self._jammed = True, True

    def step(
        self,
        still: np.ndarray,
        jammed: np.ndarray,
        moved: np.ndarray,
        busy: np.ndarray | None,
        src: np.ndarray = _NONE,
        dst: np.ndarray = _NONE,
    ) -> JamTick:
        """One tick: ``still`` and ``jammed`` (the carts' counters, int64 by slot) updated in
        place from ``moved`` (whether each cart translated this tick), ``busy`` (whether each
        has a task; None: no cart has one) and the tick's blocked pairs, src[k] blocked by cart
        dst[k] (slots). Returns the tick's stuck and deadlocked carts and its new deadlocks."""
        if busy is None:
            if self._still:
                still[:] = 0
                self._still = False
            stuck = _NONE
        else:
            still += 1
            still[moved | ~busy] = 0
            stuck = (still > self.limit).nonzero()[0]
            self._still = True
        if not len(src):
            if self._jammed:
                jammed[:] = 0
                self._jammed = False
            return _QUIET if not len(stuck) else JamTick(stuck, _NONE, 0)
        self._jammed = True
        src, dst = np.asarray(src, np.int64), np.asarray(dst, np.int64)
        inside = jam_set(len(jammed), src, dst)
        jammed += 1
        jammed[~inside] = 0
        late = jammed > self.limit
        dead = late.nonzero()[0]
        new = 0
        if len(dead) and (jammed[dead] == self.limit + 1).any():  # (someone qualified this tick)
            label = groups(len(jammed), late, src, dst)
            old = np.zeros(len(jammed), bool)
            old[label[dead[jammed[dead] > self.limit + 1]]] = True  # groups with a cart counted before
            roots = np.unique(label[dead])
            new = int(np.count_nonzero(~old[roots]))
        return JamTick(stuck, dead, new)
