"""Liveliness tokens: which carrier speaks for an agent. Pure, thread-safe; the world and the
monitor both follow these rules (docs/protocol.md, "Membership").

An agent's token is ``alive/agent/<id>`` (its own process) or ``alive/agent/<id>/host/<hid>``
(a learner host carries it). The first carrier whose token is up owns the agent; a token of
another carrier for it while the owner's is up is refused (counted) and kept on standby: when
the owner's token goes, a standby carrier takes over (a learner moved to a host, whichever
token the router reported first). So a token declared by a stranger for an agent that is alive
neither takes it over nor, when it goes, takes it out of the run. Zenoh itself merges identical
tokens: a copy of the owner's own key changes nothing either.

A token for an agent the world does not admit (``admit(aid)`` False) is refused and counted.
"""

from __future__ import annotations

import threading
from typing import Callable

__all__ = [
    "Carriers",
    "MAX_STANDBY",
]

#: Carriers kept on standby per agent (a stranger declaring many hosts' tokens is refused beyond).
MAX_STANDBY = 4


class Carriers:
    def __init__(self, admit: Callable[[int], bool] = lambda aid: True) -> None:
        self._admit = admit
        self._lock = threading.Lock()
        self.owner: dict[int, str | None] = {}  # agent -> the carrier that speaks for it
        self._hosted: dict[str, set[int]] = {}  # host -> the agents it speaks for
        self._standby: dict[int, list] = {}  # agent -> other carriers whose token is up
        self.rejected = 0

    def token(self, aid: int, host: str | None, up: bool) -> list[tuple[int, bool, str | None]]:
        """A token appeared (``up``) or went; returns the membership changes it makes, as
        (agent, up, carrier): none, one, or (a standby taking over) the owner's end and the
        new carrier's start."""
        with self._lock:
            owner = self.owner.get(aid, -1)
            if up:
                if not self._admit(aid):
                    self.rejected += 1
                    return []
                if owner == -1:
                    self._own(aid, host)
                    return [(aid, True, host)]
                if owner != host:
                    self.rejected += 1  # another carrier while the owner's token is up
                    standby = self._standby.setdefault(aid, [])
                    if host not in standby and len(standby) < MAX_STANDBY:
                        standby.append(host)
                return []
            if owner == -1 or owner != host:
                standby = self._standby.get(aid)
                if standby and host in standby:
                    standby.remove(host)
                return []
            self._disown(aid, host)
            standby = self._standby.get(aid)
            if standby:
                nxt = standby.pop(0)
                self._own(aid, nxt)
                return [(aid, False, host), (aid, True, nxt)]
            self._standby.pop(aid, None)
            return [(aid, False, host)]

    def _own(self, aid: int, host: str | None) -> None:
        self.owner[aid] = host
        if host is not None:
            self._hosted.setdefault(host, set()).add(aid)

    def _disown(self, aid: int, host: str | None) -> None:
        del self.owner[aid]
        if host is not None:
            self._hosted.get(host, set()).discard(aid)

    def carrier_of(self, aid: int) -> str | None:
        """The host that speaks for ``aid`` (None: the agent itself, or nobody)."""
        return self.owner.get(aid)

    def alive(self) -> set[int]:
        with self._lock:
            return set(self.owner)

    def hosted_by(self, host: str) -> set[int]:
        """The agents ``host`` speaks for: the live set, to read only (a test of ``<=`` on it
        runs whole under the GIL)."""
        return self._hosted.get(host, _EMPTY)


_EMPTY: frozenset = frozenset()
