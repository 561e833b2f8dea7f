"""The world's roster: who is in the fleet, and which key carries each agent's scans.

Pure (no Zenoh: publishers come from a factory the world process supplies) and in two halves:

- the **callbacks' view**, from liveliness tokens: ``token(aid, host, up)`` records an agent's
  token (``alive/agent/<id>`` for an agent with its own process, ``alive/agent/<id>/host/<hid>``
  for one carried by a learner host) by the rules of ``fleet.wire.tokens`` (the first carrier
  owns the agent; agents the world does not admit are refused) and returns the membership
  changes; ``alive_now`` and ``carrier_of`` answer the callbacks' questions (is it waited on?
  who may answer for it?);
- the **tick loop's view**: ``apply(world, aid, up, host)`` adds or removes the agent in the
  World and declares or undeclares the publisher that carries its scans; ``scan_messages``
  turns a tick's Sensing into one ``sense`` per agent with its own process and one ``hsense``
  per learner host.

The two views are apart on purpose: a token may come and go between ticks, and the World
(and its publishers) only changes between ticks, in the loop's thread.
"""

from __future__ import annotations

from typing import Any, Callable, Iterator

import logging

import numpy as np

from fleet.wire.errors import ConfigError
from fleet.wire.keys import Keys
from fleet.wire.messages import FLAG_BUMPED, FLAG_RESPAWNED, encode
from fleet.wire.tokens import Carriers
from fleet.world.sensing import ragged_ranges

log = logging.getLogger("fleet.world")

__all__ = [
    "Publisher",
    "Roster",
]

#: A publisher: anything with ``put(bytes)`` and ``undeclare()``.
Publisher = Any


class Roster:
    def __init__(
        self,
        keys: Keys,
        publisher: Callable[[str], Publisher],
        admit: Callable[[int], bool] = lambda aid: True,
    ) -> None:
        self.keys = keys
        self._publisher = publisher
        # the callbacks' view: who speaks for each agent (wire/tokens.py)
        self.carriers = Carriers(admit)
        #: joins refused for want of room (``rejected``)
        self.no_room = 0
        # the tick loop's view
        self.carrier: dict[int, str | None] = {}
        self._pubs: dict[int, Publisher] = {}
        self._host_pubs: dict[str, Publisher] = {}
        self._host_members: dict[str, set[int]] = {}

    # ------------------------------------------------------------------ the callbacks' view
    def token(self, aid: int, host: str | None, up: bool) -> list[tuple[int, bool, str | None]]:
        """An agent's token appeared (``up``) or disappeared; returns the membership changes
        for the tick loop (none when the token is refused or changes nothing)."""
        return self.carriers.token(aid, host, up)

    def carrier_of(self, aid: int) -> str | None:
        """The learner host that answers for ``aid`` (None: the agent itself, or nobody yet)."""
        return self.carriers.carrier_of(aid)

    def hosted_by(self, host: str) -> set[int]:
        """The agents ``host`` answers for (read only)."""
        return self.carriers.hosted_by(host)

    def alive_now(self) -> set[int]:
        return self.carriers.alive()

    @property
    def rejected(self) -> int:
        """Tokens refused: of agents not admitted, or of a second carrier, and joins the world
        had no room for (``contact = "block"``: no spot where a cart overlaps nothing)."""
        return self.carriers.rejected + self.no_room

    # ------------------------------------------------------------------ the tick loop's view
    def apply(self, world, aid: int, up: bool, host: str | None, added: bool = False) -> str | None:
        """Make the World and the publishers follow one token change; returns what happened
        (``"joined"``, ``"moved"``, ``"left"``) or None. ``added``: the agent was just added
        to the World by the caller (a burst of joins placed at once), so it joins."""
        if up:
            what = None
            if aid not in world or added:
                if aid not in world:
                    try:
                        world.add_agent(aid)
                    except ConfigError as e:  # (a full solid world: the join is refused, counted)
                        self.no_room += 1
                        log.warning("agent %d cannot join: %s", aid, e)
                        return None
                what = "joined"
            elif self.carrier.get(aid, -1) == host:
                return None
            else:
                what = "moved"
            self._unroute(aid)
            self.carrier[aid] = host
            if host is None:
                self._pubs[aid] = self._publisher(self.keys.sense(aid))
            else:
                members = self._host_members.setdefault(host, set())
                if not members:
                    self._host_pubs[host] = self._publisher(self.keys.host_sense(host))
                members.add(aid)
            return what
        if aid in world and self.carrier.get(aid, -1) == host:
            world.remove_agent(aid)
            self._unroute(aid)
            return "left"
        return None

    @staticmethod
    def settle(events: list[tuple[int, bool, str | None]]) -> list[tuple[int, str | None]]:
        """The agents present after a burst of token changes (aid, up, host), in id order, each
        with its carrier: how a world starting up adds them, as the in-process World does."""
        present: dict[int, tuple[bool, str | None]] = {}
        for aid, up, host in events:
            if up or present.get(aid, (False, host))[1] == host:
                present[aid] = (up, host)
        return [(aid, present[aid][1]) for aid in sorted(a for a, (up, _) in present.items() if up)]

    def routed(self, aid: int) -> bool:
        """Whether the loop has a route for ``aid``'s scans."""
        return aid in self.carrier

    def close(self) -> None:
        """Undeclare every publisher."""
        for pub in [*self._pubs.values(), *self._host_pubs.values()]:
            pub.undeclare()
        self._pubs.clear()
        self._host_pubs.clear()

    def _unroute(self, aid: int) -> None:
        """Undeclare whatever carried ``aid``'s scans (its publisher, or its share of a host's)."""
        host = self.carrier.pop(aid, -1)
        if host is None:
            pub = self._pubs.pop(aid, None)
            if pub is not None:
                pub.undeclare()
        elif host != -1:
            members = self._host_members.get(host, set())
            members.discard(aid)
            if not members:
                self._host_members.pop(host, None)
                pub = self._host_pubs.pop(host, None)
                if pub is not None:
                    pub.undeclare()

    def scan_messages(
        self, sensing, epoch: int, second_sensor: bool = False
    ) -> Iterator[tuple[Publisher, bytes]]:
        """A tick's scans as (publisher, message) pairs, each yielded as soon as it is built (the
        world puts a host's scans before it builds the next host's): a ``sense`` for each deciding
        agent with its own process, in slot order, then one ``hsense`` per learner host with its
        deciding agents' scans flat (float64 little-endian bytes). With ``second_sensor``, each
        scan says how many of its first entries are obstacles (``o``; the rest are agents)."""
        obs = sensing.n_obstacles.tolist() if second_sensor else None
        poses = sensing.poses  # odometry, when the world gives it
        goals = sensing.goals  # a scenario's carts: their next waypoints
        tasks = sensing.tasks  # ... and their tasks (an idle one answers the stations' calls)
        ids, pubs, t = sensing.ids, self._pubs, sensing.tick
        carriers = list(map(self.carrier.get, ids))  # each decider's host (None: its own process)
        # the hosts in the order of their first decider, and each decider's host as a code (-1: none)
        hosts = [h for h in dict.fromkeys(carriers) if h is not None]
        code = {h: i for i, h in enumerate(hosts)}
        code[None] = -1
        codes = np.fromiter(map(code.__getitem__, carriers), np.int64, len(ids))
        flags = np.array(sensing.respawned, dtype=np.int64) * FLAG_RESPAWNED
        if sensing.bumps is not None:
            flags |= np.array(sensing.bumps, dtype=np.int64) * FLAG_BUMPED
        for k in np.flatnonzero(codes < 0).tolist():  # agents with their own process, in slot order
            aid = ids[k]
            extra = {} if obs is None else {"o": obs[k]}
            if poses is not None:
                extra["p"] = poses[k]
            if goals is not None:
                extra["g"] = goals[k]
            if tasks is not None:
                extra["job"] = tasks[k]
            yield (
                pubs[aid],
                encode(
                    "sense",
                    t=t,
                    b=sensing.bearings[k],
                    d=sensing.distances[k],
                    f=int(flags[k]),
                    e=epoch,
                    **extra,
                ),
            )
        if not hosts:
            return
        # each host's deciders in the sensing order: one stable sort, then a slice per host
        order = np.argsort(codes, kind="stable")
        ordered = codes[order]
        lows = np.searchsorted(ordered, np.arange(len(hosts)), "left").tolist()
        highs = np.searchsorted(ordered, np.arange(len(hosts)), "right").tolist()
        bounds, id_of = sensing.bounds, np.array(ids, dtype=np.int64)
        for host, lo_h, hi_h in zip(hosts, lows, highs):
            r = order[lo_h:hi_h]
            first, last = int(r[0]), int(r[-1])
            if last - first + 1 == len(r):  # contiguous (a host of consecutive ids): slices
                lo, hi = int(bounds[first]), int(bounds[last + 1])
                b, d = sensing.flat_b[lo:hi], sensing.flat_d[lo:hi]
                n = np.diff(bounds[first : last + 2])
            else:
                n = bounds[r + 1] - bounds[r]
                _, idx = ragged_ranges(bounds[r], n)
                b, d = sensing.flat_b[idx], sensing.flat_d[idx]
            rows = (
                r.tolist()
                if (obs is not None or poses is not None or goals is not None or tasks is not None)
                else ()
            )
            extra = {} if obs is None else {"o": [obs[k] for k in rows]}
            if poses is not None:
                extra["p"] = [poses[k] for k in rows]
            if goals is not None:
                extra["g"] = [goals[k] for k in rows]
            if tasks is not None:
                extra["job"] = [tasks[k] for k in rows]
            yield (
                self._host_pubs[host],
                encode(
                    "hsense",
                    t=t,
                    ids=id_of[r].tolist(),
                    n=n.tolist(),
                    b=b.astype("<f8").tobytes(),
                    d=d.astype("<f8").tobytes(),
                    f=flags[r].tolist(),
                    e=epoch,
                    **extra,
                ),
            )
