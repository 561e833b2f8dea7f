"""Aggregation of the world's ground truth and the learners' rewards. Pure, stdlib only.

The world reports, per tick, which agents took a decision step, which of those were
closer than the collision distance (``collided``), which of those were not at their
previous decision step (``entered``: a collision event), which left the environment, and
which moved (and by how much). Learners report their rewards. From these come totals,
per-agent figures and a time series per simulated second, whose columns are the named
reporters of ``SERIES`` (Mesa's DataCollector, in small).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

__all__ = [
    "JAM_SERIES",
    "MAX_AGENTS_TRACKED",
    "Metrics",
    "SERIES",
    "SERIES_HEADER",
    "TALLY_CACHE_MIN",
    "Tally",
    "figures",
]


@dataclass(slots=True)
class Tally:
    """Counters over some span (a second, an agent, the whole run)."""

    decisions: int = 0
    collisions: int = 0
    collision_events: int = 0
    leaves: int = 0
    distance: float = 0.0
    reward_sum: float = 0.0
    rewards: int = 0
    negative_rewards: int = 0  # rewards below 0: the paper's own collision count (section 4)
    agent_ticks: int = 0  # ticks agents spent in the world (a waiting one too)
    obstacle_collisions: int = 0  # collision steps with a static obstacle that close (the rest: agents only)
    # contact and jams (fleet.world.jams; docs/formats.md, "Contacts, stuck carts and deadlocks")
    contacts: int = 0  # cart-steps whose move was cancelled (contact = "block")
    stuck_ticks: int = 0  # cart-ticks of carts with a task unmoved for more than stuck_s
    deadlocks: int = 0  # deadlocks, counted in the tick each first qualified
    deadlocked_ticks: int = 0  # cart-ticks of carts in a deadlock

    @property
    def agent_collisions(self) -> int:
        """Collision steps with only other agents closer than the collision distance: what
        coordination between agents can remove."""
        return self.collisions - self.obstacle_collisions

    @property
    def collisions_per_distance(self) -> float:
        return self.collisions / self.distance if self.distance > 0 else 0.0

    def collisions_per_agent_second(self, tick_rate: float) -> float:
        """Collisions per second an agent spent in the world: a waiting agent adds time but
        no distance, so this shows what a per-pixel figure hides."""
        return self.collisions * tick_rate / self.agent_ticks if self.agent_ticks else 0.0

    @property
    def mean_reward(self) -> float:
        return self.reward_sum / self.rewards if self.rewards else 0.0


#: Columns of the time series, each a reporter over one simulated second's tally.
SERIES: dict[str, Callable[[Tally], float]] = {
    "collisions": lambda t: t.collisions,
    "collision_events": lambda t: t.collision_events,
    "leaves": lambda t: t.leaves,
    "distance": lambda t: round(t.distance, 6),
    "collisions_per_distance": lambda t: round(t.collisions_per_distance, 6),
    "mean_reward": lambda t: round(t.mean_reward, 6),
    "decisions": lambda t: t.decisions,
    "negative_rewards": lambda t: t.negative_rewards,
    "agent_ticks": lambda t: t.agent_ticks,
}

#: The jam columns, after the cumulative ones (the older columns keep their places).
JAM_SERIES: dict[str, Callable[[Tally, float], float]] = {
    "contacts": lambda t, rate: t.contacts,
    "stuck_seconds": lambda t, rate: round(t.stuck_ticks / rate, 6),
    "deadlocks": lambda t, rate: t.deadlocks,
    "deadlocked_seconds": lambda t, rate: round(t.deadlocked_ticks / rate, 6),
}

SERIES_HEADER = ("second", *SERIES, "cum_collisions", "cum_leaves", "cum_distance", *JAM_SERIES)

#: From this many deciders in a tick on, their tallies are kept in a list for the next tick
#: (the same deciders again: no lookups); below it, looking them up is cheaper than comparing.
TALLY_CACHE_MIN = 64

#: Most agents with a tally of their own: a world holds at most 100,000, so more ids than twice
#: that (forged ones) are counted in the totals only, and the monitor's memory stays bounded.
MAX_AGENTS_TRACKED = 200_000


@dataclass
class Metrics:
    """Running aggregation of one run. Feed it with ``record_tick`` and ``record_reward``."""

    tick_rate: float
    total: Tally = field(default_factory=Tally)
    agents: dict[int, Tally] = field(default_factory=dict)
    seconds: dict[int, Tally] = field(default_factory=dict)
    last_tick: int = -1
    _emitted: int = 0
    _cum: Tally = field(default_factory=Tally)
    # the tallies of the last list of deciders, in its order: the next tick's deciders are
    # most often the same list, whose tallies are then not looked up again
    _last_ids: list = field(default_factory=list, repr=False)
    _last_tallies: list = field(default_factory=list, repr=False)

    def to_state(self) -> dict:
        """Everything needed to continue this aggregation elsewhere (JSON-able): a restarted
        monitor picks up from it."""

        def tally(t: Tally) -> list:
            return [
                t.decisions,
                t.collisions,
                t.collision_events,
                t.leaves,
                t.distance,
                t.reward_sum,
                t.rewards,
                t.negative_rewards,
                t.agent_ticks,
                t.obstacle_collisions,
                t.contacts,
                t.stuck_ticks,
                t.deadlocks,
                t.deadlocked_ticks,
            ]

        return {
            "tick_rate": self.tick_rate,
            "total": tally(self.total),
            "cum": tally(self._cum),
            "emitted": self._emitted,
            "last_tick": self.last_tick,
            "agents": {str(a): tally(t) for a, t in self.agents.items()},
            "seconds": {str(k): tally(t) for k, t in self.seconds.items() if k >= self._emitted},
        }

    @classmethod
    def from_state(cls, st: dict) -> "Metrics":
        """The inverse of ``to_state``; ValueError (or KeyError, TypeError) on a bad state."""

        def tally(v: list) -> Tally:
            d, c, e, lv, dist, rs, rn, *more = v  # a state written before the last counters has fewer
            rest = ([int(x) for x in more] + [0] * 7)[:7]
            return Tally(int(d), int(c), int(e), int(lv), float(dist), float(rs), int(rn), *rest)

        m = cls(float(st["tick_rate"]))
        m.total, m._cum = tally(st["total"]), tally(st["cum"])
        m._emitted, m.last_tick = int(st["emitted"]), int(st["last_tick"])
        m.agents = {int(a): tally(t) for a, t in st["agents"].items()}
        m.seconds = {int(k): tally(t) for k, t in st["seconds"].items()}
        return m

    def _second(self, tick: int) -> Tally:
        sec = int(tick // self.tick_rate)
        b = self.seconds.get(sec)
        if b is None:
            b = self.seconds[sec] = Tally()
        return b

    def _tallies_of(self, ids: list) -> list[Tally]:
        """Each of ``ids``'s tally, in order (created as ``_agent`` creates them)."""
        if ids != self._last_ids:
            get, agent = self.agents.get, self._agent
            self._last_tallies = [get(aid) or agent(aid) for aid in ids]
            self._last_ids = list(ids)
        return self._last_tallies

    def _agent(self, aid: int) -> Tally:
        t = self.agents.get(aid)
        if t is None:
            if len(self.agents) >= MAX_AGENTS_TRACKED:
                return Tally()  # beyond the bound: in the totals, not per agent (docs/protocol.md)
            t = self.agents[aid] = Tally()
        return t

    def record_events(self, ev) -> None:
        """``record_tick`` of one tick's ground truth as the world gives it (``TickEvents``,
        fleet.world.sim, read by its fields): the in-process runner's path, beside the events
        message's (monitor/ingest.py)."""
        self.record_tick(
            ev.tick,
            ev.decided,
            ev.collided,
            ev.entered,
            ev.left,
            ev.moved,
            ev.step,
            ev.present,
            ev.by_obstacle,
            blocked=ev.blocked,
            stuck=ev.stuck,
            deadlocks=ev.deadlocks,
            deadlocked=ev.deadlocked,
        )

    def record_tick(
        self,
        tick: int,
        decided: Iterable[int],
        collided: Iterable[int],
        entered: Iterable[int],
        left: Iterable[int],
        moved: Iterable[int],
        step: float,
        present: int = 0,
        by_obstacle: Iterable[int] = (),
        *,
        blocked: Iterable[int] = (),
        stuck: Iterable[int] = (),
        deadlocks: int = 0,
        deadlocked: Iterable[int] = (),
    ) -> None:
        """The world's events of one tick; ``present``: agents in the world during it;
        ``by_obstacle``: those of ``collided`` with a static obstacle that close; ``blocked``
        (contacts), ``stuck``, ``deadlocks`` (new ones) and ``deadlocked``: its jams
        (fleet.world.jams)."""
        sec = self._second(tick)
        if blocked or stuck or deadlocked:
            self._jams(sec, list(blocked), list(stuck), int(deadlocks), list(deadlocked))
        decided, collided, entered, left, moved = (list(x) for x in (decided, collided, entered, left, moved))
        by_obstacle = list(by_obstacle)
        for t in (self.total, sec):
            t.decisions += len(decided)
            t.collisions += len(collided)
            t.obstacle_collisions += len(by_obstacle)
            t.collision_events += len(entered)
            t.leaves += len(left)
            t.distance += step * len(moved)
            t.agent_ticks += present
        get, agent = self.agents.get, self._agent  # (get first: the common case, no call)
        if len(decided) >= TALLY_CACHE_MIN:
            for t in self._tallies_of(decided):
                t.decisions += 1
        else:
            for aid in decided:
                (get(aid) or agent(aid)).decisions += 1
        for aid in collided:
            (get(aid) or agent(aid)).collisions += 1
        for aid in by_obstacle:
            (get(aid) or agent(aid)).obstacle_collisions += 1
        for aid in entered:
            (get(aid) or agent(aid)).collision_events += 1
        for aid in left:
            (get(aid) or agent(aid)).leaves += 1
        for aid in moved:
            (get(aid) or agent(aid)).distance += step
        self.last_tick = max(self.last_tick, tick)

    def _jams(self, sec: Tally, blocked: list, stuck: list, deadlocks: int, deadlocked: list) -> None:
        for t in (self.total, sec):
            t.contacts += len(blocked)
            t.stuck_ticks += len(stuck)
            t.deadlocks += deadlocks
            t.deadlocked_ticks += len(deadlocked)
        get, agent = self.agents.get, self._agent
        for aid in blocked:
            (get(aid) or agent(aid)).contacts += 1
        for aid in stuck:
            (get(aid) or agent(aid)).stuck_ticks += 1
        for aid in deadlocked:
            (get(aid) or agent(aid)).deadlocked_ticks += 1

    def record_rewards(self, tick: int, ids: Iterable[int], rewards: Iterable[float | None]) -> None:
        """The rewards of one tick's deciders (None: not known), as ``record_reward`` each, in
        order (so every sum adds the same numbers in the same order)."""
        tot, sec = self.total, self._second(tick)
        ids = list(ids)
        big = len(ids) >= TALLY_CACHE_MIN
        get, agent = self.agents.get, self._agent
        # the totals' and the second's sums in locals: the same additions in the same order
        tot_sum, sec_sum, n, neg = tot.reward_sum, sec.reward_sum, 0, 0
        for aid, t, r in zip(ids, self._tallies_of(ids) if big else ids, rewards):
            if r is None:
                continue
            tot_sum += r
            sec_sum += r
            n += 1
            if not big:
                t = get(aid) or agent(aid)
            t.reward_sum += r
            t.rewards += 1
            if r < 0:
                neg += 1
                t.negative_rewards += 1
        tot.reward_sum, sec.reward_sum = tot_sum, sec_sum
        tot.rewards += n
        sec.rewards += n
        tot.negative_rewards += neg
        sec.negative_rewards += neg

    def record_reward(self, aid: int, tick: int, reward: float) -> None:
        """A learner's reward for its decision step at ``tick``."""
        self.record_rewards(tick, (aid,), (reward,))

    def rows(self, final: bool = False) -> list[list]:
        """Time-series rows of the seconds now complete (all of them when ``final``).

        A second is complete once the world has reported a tick two seconds later (rewards
        from remote learners may trail the world's events a little). Each row is returned
        once; a second with no tick at all gets a row of zeros.
        """
        if final:
            upto = max(self.seconds, default=-1) + 1
        else:
            upto = int(self.last_tick // self.tick_rate) - 1
        out = []
        while self._emitted < upto:
            sec = self._emitted
            t = self.seconds.get(sec, Tally())
            c = self._cum
            c.collisions += t.collisions
            c.leaves += t.leaves
            c.distance += t.distance
            out.append(
                [
                    sec,
                    *(f(t) for f in SERIES.values()),
                    c.collisions,
                    c.leaves,
                    round(c.distance, 6),
                    *(f(t, self.tick_rate) for f in JAM_SERIES.values()),
                ]
            )
            self._emitted += 1
        return out

    def totals(self) -> dict:
        return figures(self.total, self.tick_rate)

    def per_agent(self) -> dict[str, dict]:
        return {str(aid): figures(t, rate=self.tick_rate) for aid, t in sorted(self.agents.items())}


def figures(t: Tally, tick_rate: float | None = None, rate: float | None = None) -> dict:
    """The reported figures of a tally (a run's totals, or one agent's). The agent-second
    figures need ``tick_rate`` and are the run's only (ticks are counted per run, not per agent);
    the cart-seconds of the jams need the tick rate, ``rate`` (``tick_rate`` unless given), and
    are there only with one; deadlocks are the run's only (a deadlock is a group's)."""
    out = {
        "collisions": t.collisions,
        "collision_events": t.collision_events,
        "obstacle_collisions": t.obstacle_collisions,
        "agent_collisions": t.agent_collisions,
        "leaves": t.leaves,
        "distance": round(t.distance, 6),
        "collisions_per_distance": round(t.collisions_per_distance, 6),
        "decisions": t.decisions,
        "mean_reward": round(t.mean_reward, 6),
        "negative_rewards": t.negative_rewards,
    }
    if tick_rate:
        out["agent_seconds"] = round(t.agent_ticks / tick_rate, 6)
        out["collisions_per_agent_second"] = round(t.collisions_per_agent_second(tick_rate), 6)
    rate = rate or tick_rate
    out["contacts"] = t.contacts
    if tick_rate:  # (a deadlock is a group's: counted per run, not per agent)
        out["deadlocks"] = t.deadlocks
    if rate:
        out["stuck_seconds"] = round(t.stuck_ticks / rate, 6)
        out["deadlocked_seconds"] = round(t.deadlocked_ticks / rate, 6)
    return out
