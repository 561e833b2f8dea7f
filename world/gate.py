"""The world's tick gate: which actions a tick waits for, which it takes, and what it counts.

Pure and thread-safe (its own lock, no I/O): the world process's subscriber callbacks hand it
each action as it arrives, the tick loop opens and closes ticks. One tick goes::

    gate.open(tick, deciding, alive)     # expect the actions of the deciding agents alive now
    gate.take(aid, t, action, reward)    # from the callbacks, any number of times
    gate.drop(aid)                       # a token lost mid-tick: no longer waited on
    gate.wait(timeout)                   # True once every expected action is in
    actions, decisions, missing = gate.close(deciding, realtime)

Rules (docs/protocol.md, "The tick"):

- an action for the open tick from an expected agent is taken once; a second one, or one
  from an agent not asked this tick, is rejected;
- an action for a tick already stepped, at most 2 ticks late and newer than the agent's last
  taken one, is a late arrival: applied at the next tick unless a fresher one came; older than
  that it is stale (counted, not applied); a repeat of a taken tick is rejected;
- an action for a future tick, or from an agent not in the world, is rejected;
- at close, an expected agent with no action is a deadline miss (realtime) or a lockstep
  timeout; a timed-out agent is not waited on again until it answers (a frozen cart costs
  the fleet one timeout, not one per tick).
"""

from __future__ import annotations

import collections
import operator
import threading
import time
from typing import Callable, Iterable

__all__ = [
    "LATE_TICKS",
    "TickGate",
]

#: An action this many ticks late is still applied (at the next tick); an older one is stale.
LATE_TICKS = 2

_first = operator.itemgetter(0)


class TickGate:
    """Collects one tick's actions at a time. ``member(aid)`` says whether an agent is in the
    world (an action from one that is not is rejected)."""

    def __init__(self, member: Callable[[int], bool], now: Callable[[], float] = time.perf_counter) -> None:
        self._lock = threading.Lock()
        self._member = member
        self._now = now
        self._all_in = threading.Event()
        self.tick = -1  # the tick being collected (or the last one)
        self.closed = True
        self.expect: set[int] = set()
        self.acts: dict[int, tuple[int, float | None]] = {}
        self.late_actions: dict[int, int] = {}  # late arrivals, applied at the next tick
        self.answered: dict[int, int] = {}  # the last tick each agent's action was taken for
        self.unresponsive: set[int] = set()  # lockstep: timed out, not waited on until they answer
        self.all_in_at = 0.0  # when the last expected action came in
        # counters (cumulative; a resumed world sets them from its checkpoint)
        self.rejected = 0  # malformed, foreign, repeated or future actions
        self.deadline_misses = 0  # realtime: expected actions not in by the deadline
        self.lockstep_timeouts = 0  # lockstep: expected actions not in within the agent timeout
        self.late_arrivals = 0  # came after their tick, applied at the next one
        self.stale = 0  # came more than LATE_TICKS late: not applied
        self.misses: collections.Counter = collections.Counter()  # deadline misses per agent

    # ------------------------------------------------------------------ the loop's side
    def open(self, tick: int, deciding: Iterable[int], alive: set[int]) -> None:
        """Start collecting ``tick``: expect the deciding agents that are alive and answer."""
        with self._lock:
            self.tick = tick
            self.acts = {}
            expect = set(deciding)
            expect.intersection_update(alive)  # (set operations: a host's thousand agents in a few)
            if self.unresponsive:
                expect -= self.unresponsive
            self.expect = expect
            self.closed = False
            self._all_in.clear()
            self._check_all_in()

    def wait(self, timeout: float) -> bool:
        """Block until every expected action is in (True) or ``timeout`` seconds pass."""
        return self._all_in.wait(max(0.0, timeout))

    @property
    def all_in(self) -> bool:
        return self._all_in.is_set()

    def close(self, deciding: Iterable[int], realtime: bool) -> tuple[dict[int, int], dict, set[int]]:
        """End the tick. Returns the actions for the world (late arrivals of earlier ticks
        included for deciding agents that sent nothing fresher), the decisions taken this tick
        ({aid: (action, reward)}), and the expected agents that sent nothing (counted as
        deadline misses in realtime, as timeouts in lockstep)."""
        with self._lock:
            self.closed = True
            got = self.acts
            missing = self.expect.difference(got)
            if missing:
                if realtime:
                    self.deadline_misses += len(missing)
                    self.misses.update(missing)
                else:
                    self.lockstep_timeouts += len(missing)
                    self.unresponsive |= missing
            actions = dict(zip(got, map(_first, got.values())))
            late = self.late_actions
            if late:  # (none, the usual case: no pass over the deciders)
                for aid in deciding:
                    if aid not in actions and aid in late:
                        actions[aid] = late[aid]
                self.late_actions = {}
            return actions, got, missing

    def count_rejected(self, n: int = 1) -> None:
        """A message the world refused before it reached the gate (malformed, wrong key)."""
        with self._lock:
            self.rejected += n

    # ------------------------------------------------------------------ the callbacks' side
    def take(self, aid: int, t: int, action: int, reward: float | None) -> None:
        """Agent ``aid``'s action for tick ``t``."""
        with self._lock:
            self._take(aid, t, action, reward)

    def take_many(self, ids: list[int], t: int, actions: list[int], rewards: list, carried: set[int]) -> None:
        """A learner host's actions for its agents; ``carried``: the agents it answers for
        (the others are rejected). The usual case, this tick's first answer for expected
        agents all of the host, is taken in a few set operations."""
        with self._lock:
            if t == self.tick and not self.closed:
                idset = set(ids)
                if (
                    len(idset) == len(ids)
                    and idset <= carried
                    and idset <= self.expect
                    and idset.isdisjoint(self.acts)
                ):
                    self.acts.update(zip(ids, zip(actions, rewards)))
                    self.answered.update(dict.fromkeys(ids, t))
                    if self.unresponsive:
                        self.unresponsive -= idset
                    self._check_all_in()
                    return
            for aid, a, r in zip(ids, actions, rewards):
                if aid not in carried:
                    self.rejected += 1  # not an agent of this host
                else:
                    self._take(aid, t, a, r)

    def drop(self, aid: int) -> None:
        """Agent ``aid`` is gone (its token disappeared): the open tick no longer waits for it."""
        with self._lock:
            if aid in self.expect and aid not in self.acts:
                self.expect.discard(aid)
                self._check_all_in()

    # ------------------------------------------------------------------ inside the lock
    def _take(self, aid: int, t: int, a: int, r: float | None) -> None:
        if aid in self.unresponsive and t >= self.tick - LATE_TICKS:
            self.unresponsive.discard(aid)  # it answers again: waited on from the next tick
        if t == self.tick and not self.closed:
            if aid in self.expect and aid not in self.acts:
                self.acts[aid] = (a, r)
                self.answered[aid] = t
                self._check_all_in()
            else:
                self.rejected += 1  # a duplicate, or an agent that was not asked this tick
        elif t > self.tick or not self._member(aid):
            self.rejected += 1  # a future tick, or an agent that is not in the world
        elif self.tick - LATE_TICKS <= t and t > self.answered.get(aid, -1):
            self.answered[aid] = t  # its first answer for a tick already stepped: the next tick's
            self.late_arrivals += 1
            self.late_actions[aid] = a
        elif t <= self.answered.get(aid, -1):
            self.rejected += 1  # a repeat of an action already taken
        else:
            self.stale += 1  # too late to apply: not malformed, just old

    def _check_all_in(self) -> None:
        """The one place that says a tick has every action it waits for."""
        if not self._all_in.is_set() and len(self.acts) >= len(self.expect):
            self.all_in_at = self._now()
            self._all_in.set()
