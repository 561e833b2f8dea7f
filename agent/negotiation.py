"""Agent-to-agent negotiation (the paper's section 5.1: "a negotiating mechanism to help with
space allocation ... agent-to-agent"), decentralised: no world, no map. Pure, stdlib.

What an agent needs, and has: its own pose (odometry: with negotiation on, each ``sense``
carries ``p`` = x, y, heading), its motion, its id. Nothing of the obstacles.

The protocol (docs/protocol.md, "Negotiation"):

1. After it decides tick t, an agent publishes its **intent** on the key of its spatial cell
   (``cell/<cx>/<cy>/intent``, cells of ``cell_size`` px): its id, t, where it is and where
   the action it applies takes it.
2. At tick t+1, before it applies the action its learner chose, it reads the intents of tick
   t. A neighbour is expected one more step along its claim. If the chosen action brings the
   agent within ``radius`` px of where a neighbour is expected, closer than it is now, and
   that neighbour has **priority**, the agent **yields**. Priority (``priority``) is the lower
   id (``id``, the default), or a rank drawn afresh every ``rotate_ticks`` ticks from the
   agent's id and the period (``rotating``: ``rank``), so that no agent gives way to the same
   neighbour for ever. The yield (``yield_by``) is Wait (``wait``, the default; TurnRight, keep
   right, with Wait disabled), or a turn away (``turn``: of TurnLeft and TurnRight, the one
   that ends farther from where the neighbour is expected; TurnRight on a tie), so that the
   agent keeps moving. Only a neighbour that was within ``reach`` = radius + 3 steps can be in
   the way, by the geometry of the rule.
3. So an agent listens to the cells that the discs of ``reach`` + 1 step around where it is
   and where it goes touch (``listen_cells``). It declares the new ones when it decides,
   before it sends its action, so they are in place before its neighbours decide the next
   tick. It drops only cells that no longer touch the disc around where it is, so none that
   the intents of this tick need.

The agent that goes first in any group never yields, so negotiation alone never deadlocks a group. The
learner is not told: its update (Algorithm 4) is on the look-ahead of the action it chose,
which is what it learns from either way; only the applied action changes. An agent hears
nothing until its cells have been in place for a whole tick: at its first two decisions, and
at the first two after a respawn (it had not listened where it now is).

In lockstep the intents of tick t reach every neighbour before its scan of t+1: an agent sends
its intent before its action, the world steps only when every action is in, and the world's
router forwards in order. So the rule reads the same intents in both transports. The
in-process runner applies it with ``NegotiationBus``, the same rule, and the digests are
equal (tests/integration/test_negotiation.py).
"""

from __future__ import annotations

import math
from collections import namedtuple

from fleet.rules.geometry import reading
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT, turn_sign
from fleet.wire.arith import R2D, directions_of, turn_table
from fleet.wire.messages import ADVICE_WINDOW, MAX_ADVICE_HOLD, Advice

__all__ = [
    "AdviceBoard",
    "CELL_SIZE",
    "Intent",
    "IntentBook",
    "NegotiationBus",
    "Negotiator",
    "PER_TICK",
    "RADIUS",
    "advised",
    "cell_of",
    "cells_touching",
    "decide",
    "listen_cells",
    "near",
    "next_position",
    "predicted",
    "rank",
    "reach",
]

#: One agent's claim for the next tick: id, the tick it decided, where it is, where it goes.
Intent = namedtuple("Intent", ["id", "t", "x", "y", "nx", "ny"])

#: Defaults: cells of the sensor's range, a claim's radius of twice the collision distance.
CELL_SIZE, RADIUS = 100.0, 20.0


def cell_of(x: float, y: float, size: float = CELL_SIZE) -> tuple[int, int]:
    return int(math.floor(x / size)), int(math.floor(y / size))


def reach(radius: float, speed: float) -> float:
    """How far a neighbour can be and still be in the way (``Negotiator.decide``): my step, the
    claim's radius, and the two steps by which a neighbour's claim is carried on."""
    return radius + 3.0 * speed


def cells_touching(x: float, y: float, r: float, size: float) -> set[tuple[int, int]]:
    """The cells of side ``size`` that the disc of radius ``r`` around (x, y) touches (its
    bounding box's cells: a superset, never missing one)."""
    x0, y0 = cell_of(x - r, y - r, size)
    x1, y1 = cell_of(x + r, y + r, size)
    return {(i, j) for i in range(x0, x1 + 1) for j in range(y0, y1 + 1)}


def listen_cells(pose, nxt, radius: float, speed: float, size: float) -> set[tuple[int, int]]:
    """The cells an agent at ``pose`` going to ``nxt`` listens to after its decision: those the
    discs of ``reach`` + 1 step around both touch."""
    r = reach(radius, speed) + speed
    return cells_touching(pose[0], pose[1], r, size) | cells_touching(nxt[0], nxt[1], r, size)


def near(intents, pose, radius: float, speed: float) -> list[Intent]:
    """The intents of neighbours within ``reach`` of ``pose``: the only ones that can matter
    (so the set an agent hears beyond them, which depends on timing, never does)."""
    r2 = reach(radius, speed) * reach(radius, speed)
    x, y = pose[0], pose[1]
    return [i for i in intents if (i.x - x) * (i.x - x) + (i.y - y) * (i.y - y) <= r2]


def predicted(heard, pose, turn_deg: float) -> list[list[float]]:
    """Where each neighbour of ``heard`` is expected next tick (one more step along its claim,
    as the rule expects it), as a scan's [bearing, distance] from ``pose``: the predicted
    obstacles a learner's look-ahead adds (``--intents-ahead``). Only the intents within reach
    (``near``), so the same in both transports."""
    x, y, h = pose
    heading = (round(h * R2D / turn_deg) % directions_of(turn_deg)) * turn_deg  # (odometry: whole steps)
    out = []
    for it in heard:
        dx, dy = 2.0 * it.nx - it.x - x, 2.0 * it.ny - it.y - y
        out.append(reading(dx, dy, heading))
    return out


def next_position(
    x: float, y: float, heading: float, action: int, speed: float, turn_deg: float
) -> tuple[float, float]:
    """Where ``action`` takes an agent at (x, y) heading ``heading`` (radians): the world's own
    step (world/sim.py: turn by whole steps, then move by ``speed`` along the new heading's
    tabled vector unless Wait). The odometry's heading is k turn steps; rounding recovers k."""
    if action == WAIT:
        return x, y
    n = directions_of(turn_deg)
    k = (round(heading * R2D / turn_deg) + turn_sign(action)) % n
    cos_t, sin_t = turn_table(n)
    return x + speed * cos_t[k], y + speed * sin_t[k]


_MASK64 = (1 << 64) - 1


def rank(agent_id: int, period: int) -> int:
    """An agent's rank in ``period`` under the rotating priority (the lower goes first):
    splitmix64 of (id, period), integers only, so every agent computes its neighbours' alike."""
    z = (agent_id * 0x9E3779B97F4A7C15 + period * 0xBF58476D1CE4E5B9 + 0x94D049BB133111EB) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


class Negotiator:
    """One agent's side of the rule."""

    __slots__ = (
        "id",
        "speed",
        "turn_deg",
        "radius",
        "wait_enabled",
        "yields",
        "yield_by",
        "priority",
        "rotate_ticks",
    )

    def __init__(
        self,
        agent_id: int,
        speed: float,
        turn_deg: float,
        radius: float = RADIUS,
        wait_enabled: bool = True,
        yield_by: str = "wait",
        priority: str = "id",
        rotate_ticks: int = 125,
    ) -> None:
        self.id, self.speed, self.turn_deg, self.radius = agent_id, speed, turn_deg, radius
        self.wait_enabled = wait_enabled
        self.yield_by, self.priority, self.rotate_ticks = yield_by, priority, rotate_ticks
        self.yields = 0

    def outranks(self, other: int, t: int) -> bool:
        """Whether agent ``other`` goes before this one at tick ``t`` (its intents' tick + 1)."""
        if self.priority == "id":
            return other < self.id
        p = t // self.rotate_ticks
        return (rank(other, p), other) < (rank(self.id, p), self.id)

    def decide(self, pose, action: int, intents, go: bool = False) -> int:
        """The action to apply: ``action``, or the yield if a neighbour with priority is in the
        way (``go``: a mediator told this agent to go: it does not give way)."""
        x, y, h = pose
        turning = self.yield_by == "turn"
        if go or action == WAIT or not turning and not self.wait_enabled and action == TURN_RIGHT:
            return action  # standing still, or already keeping right: nothing to give way to
        mx, my = next_position(x, y, h, action, self.speed, self.turn_deg)
        r2 = self.radius * self.radius
        for it in intents:
            if not self.outranks(it.id, it.t + 1):
                continue  # no priority over this agent
            ex, ey = 2.0 * it.nx - it.x, 2.0 * it.ny - it.y  # one more step along its claim
            d1 = (mx - ex) * (mx - ex) + (my - ey) * (my - ey)  # (products: ``**`` is libm's pow)
            if d1 < r2 and d1 < (x - ex) * (x - ex) + (y - ey) * (y - ey):
                if turning:
                    turn = self._away(x, y, h, ex, ey)
                    if turn == action:
                        return action  # already turning away: nothing to give way to
                    self.yields += 1
                    return turn
                self.yields += 1
                return WAIT if self.wait_enabled else TURN_RIGHT
        return action

    def _away(self, x: float, y: float, h: float, ex: float, ey: float) -> int:
        """Of TurnLeft and TurnRight, the one whose next position is farther from (ex, ey)
        (TurnRight, keep right, on a tie)."""
        lx, ly = next_position(x, y, h, TURN_LEFT, self.speed, self.turn_deg)
        rx, ry = next_position(x, y, h, TURN_RIGHT, self.speed, self.turn_deg)
        dl = (lx - ex) * (lx - ex) + (ly - ey) * (ly - ey)
        dr = (rx - ex) * (rx - ex) + (ry - ey) * (ry - ey)
        return TURN_LEFT if dl > dr else TURN_RIGHT

    def intent(self, t: int, pose, applied: int) -> Intent:
        x, y, h = pose
        nx, ny = next_position(x, y, h, applied, self.speed, self.turn_deg)
        return Intent(self.id, t, x, y, nx, ny)


#: What an agent keeps of its neighbours' intents: those of ticks from its own last one to
#: ``ahead`` after it (an intent of tick t is read at t + 1; a neighbour runs at most a Wait
#: ahead of an agent that waits), at most PER_TICK of them a tick. The rest is refused and
#: counted: a flood of far-future intents neither grows its memory nor delays it.
PER_TICK = 1024


class IntentBook:
    """The intents an agent has heard, by tick: those of tick t are read at t+1. Fed from
    subscriber callbacks (one dict operation each: atomic under the GIL); bounded to a window
    of ticks after the agent's own (``now``) and to PER_TICK intents a tick."""

    __slots__ = ("by_tick", "now", "ahead")

    def __init__(self, ahead: int = 16) -> None:
        self.by_tick: dict[int, dict[int, Intent]] = {}
        self.now = -1  # the agent's last tick (set by its learner process)
        self.ahead = ahead

    def add(self, it: Intent) -> bool:
        """Keep ``it``; False (refused) for a tick outside the window or a tick already full."""
        if not (self.now - 1 <= it.t <= max(self.now, 0) + self.ahead):
            return False
        tick = self.by_tick.setdefault(it.t, {})
        if it.id not in tick and len(tick) >= PER_TICK:
            return False
        tick[it.id] = it
        return True

    def of(self, t: int) -> list[Intent]:
        """The intents of tick ``t``; older ones are forgotten."""
        for old in [k for k in self.by_tick if k < t]:
            self.by_tick.pop(old, None)
        return list(self.by_tick.get(t, {}).values())


class NegotiationBus:
    """The rule for every agent of one process (the in-process runner): each deciding agent
    reads the intents of the previous tick within its reach, as over Zenoh, and the messages
    that would flow are counted (``sent``: intents published; ``heard``: deliveries to the
    agents listening to their cells, with the cells each listened to at the start of the tick;
    ``yields``)."""

    def __init__(
        self,
        speed: float,
        turn_deg: float,
        radius: float = RADIUS,
        cell_size: float = CELL_SIZE,
        wait_enabled: bool = True,
        yield_by: str = "wait",
        priority: str = "id",
        rotate_ticks: int = 125,
    ) -> None:
        self.speed, self.turn_deg, self.radius, self.cell = speed, turn_deg, radius, cell_size
        self.wait_enabled = wait_enabled
        self.rule = (yield_by, priority, rotate_ticks)
        self.agents: dict[int, Negotiator] = {}
        self.listening: dict[int, set] = {}  # agent -> the cells it listens to
        self.since: dict[int, int] = {}  # agent -> the decision from which its cells are where it is
        self.last: list[Intent] = []  # the intents of the last tick
        self.last_tick = -1
        self.sent = self.heard = 0

    @property
    def yields(self) -> int:
        return sum(n.yields for n in self.agents.values())  # portable: integers

    def negotiator(self, aid: int) -> Negotiator:
        n = self.agents.get(aid)
        if n is None:
            n = self.agents[aid] = Negotiator(
                aid, self.speed, self.turn_deg, self.radius, self.wait_enabled, *self.rule
            )
        return n

    def hear(self, t: int, ids, poses, respawned) -> list[list[Intent]]:
        """What each deciding agent of ``ids`` hears at tick ``t``: the intents of tick t - 1
        within its reach, once its cells have stood a whole tick (as over Zenoh). Call it once a
        tick, before ``tick`` (which calls it itself when not given what it returned)."""
        previous = self.last if self.last_tick == t - 1 else []
        out = []
        for aid, pose, moved in zip(ids, poses, respawned):
            if moved or aid not in self.since:
                self.since[aid] = t
            out.append(
                near([i for i in previous if i.id != aid], pose, self.radius, self.speed)
                if self.since[aid] <= t - 2
                else []
            )
        return out

    def tick(
        self,
        t: int,
        ids,
        poses,
        actions,
        respawned,
        board: AdviceBoard | None = None,
        heard: list | None = None,
    ) -> list[int]:
        """One tick: the applied actions of the deciding agents ``ids`` (poses: x, y, heading;
        ``respawned``: put back at their start since their last decision; ``board``: a
        mediator's advice; ``heard``: ``hear``'s, if it was called this tick), each decided by
        ``fleet.agent.carry.decide``."""

        if heard is None:
            heard = self.hear(t, ids, poses, respawned)
        applied = []
        now: list[Intent] = []
        listeners: dict = {}
        for cells in self.listening.values():
            for c in cells:
                listeners[c] = listeners.get(c, 0) + 1
        for aid, pose, a, near_it in zip(ids, poses, actions, heard):
            neg = self.negotiator(aid)
            a2 = decide(a, aid, t, board, self.wait_enabled, neg, pose, near_it)
            applied.append(a2)
            it = neg.intent(t, pose, a2)
            now.append(it)
            self.heard += listeners.get(cell_of(it.x, it.y, self.cell), 0)
        self.sent += len(ids)
        for aid, pose, it in zip(ids, poses, now):
            self.listening[aid] = listen_cells(pose, (it.nx, it.ny), self.radius, self.speed, self.cell)
        self.last, self.last_tick = now, t
        return applied

    def forget(self, aid: int) -> None:
        self.listening.pop(aid, None)
        self.since.pop(aid, None)


# --------------------------------------------------------------------- the mediator's advice
#: Advice an agent takes: for a snapshot at most ADVICE_WINDOW ticks from its own last tick
#: (either way: an agent in a Wait hears of later snapshots), holding at most MAX_ADVICE_HOLD
#: ticks after it (the mediator's --hold is bounded by it). Anything else is refused and
#: counted: one forged "wait until 2^62" cannot freeze a fleet, nor shut out the real
#: mediator's next advice.


class AdviceBoard:
    """What an agent (or the in-process runner, for all its agents) knows of the latest advice.
    Advice applies after the tick of the snapshot it came from, up to its ``until``.
    ``turn_deg``: the world's turn step, by which a steered agent turns toward its heading."""

    __slots__ = ("advice", "turn_deg", "steers", "steered")

    def __init__(self, turn_deg: float = 10.0) -> None:
        self.advice: Advice | None = None
        self.turn_deg = turn_deg
        self.steers: dict[int, int] = {}  # the latest advice's headings, by agent
        self.steered = 0  # decisions a heading replaced

    def hear(self, advice: Advice, now: int) -> bool:
        """Take ``advice`` (wire.messages.Advice), heard at tick ``now`` (the listener's last
        tick; -1 before its first), unless a newer one is known; False if refused (outside the
        window, holding too long, or heard before any tick)."""
        if (
            now < 0
            or not (now - ADVICE_WINDOW <= advice.t <= now + ADVICE_WINDOW)
            or not (advice.t <= advice.until <= advice.t + MAX_ADVICE_HOLD)
        ):
            return False
        if self.advice is None or advice.t >= self.advice.t:
            self.advice = Advice(advice.t, frozenset(advice.go), frozenset(advice.wait), advice.until)
            self.steers = dict(advice.steer)
        return True

    def heading(self, aid: int, t: int) -> int | None:
        """The heading (whole degrees) agent ``aid`` is steered to at tick ``t``, or None."""
        a = self.advice
        if a is None or not self.steers or not a.t < t <= a.until:
            return None
        return self.steers.get(aid)

    def toward(self, heading_rad: float, deg: int) -> int:
        """The action that turns an agent heading ``heading_rad`` (its odometry: whole turn steps)
        one step toward ``deg`` degrees: KeepGoing once on it (the nearer way round; right on a
        tie)."""
        n = directions_of(self.turn_deg)
        k = round(heading_rad * R2D / self.turn_deg) % n
        goal = int(math.floor(deg / self.turn_deg + 0.5)) % n
        diff = (goal - k) % n
        if diff == 0:
            return KEEP_GOING
        return TURN_RIGHT if 2 * diff <= n else TURN_LEFT

    def told(self, aid: int, t: int) -> str | None:
        """``"go"``, ``"wait"`` or None for agent ``aid`` at tick ``t``."""
        a = self.advice
        if a is None or not a.t < t <= a.until:
            return None
        if aid in a.go:
            return "go"
        if aid in a.wait:
            return "wait"
        return None


def advised(told: str | None, action: int, wait_enabled: bool) -> int:
    """The action an agent applies under advice: Wait (or, with Wait disabled, TurnRight) when
    told to wait; its own otherwise."""
    if told == "wait":
        return WAIT if wait_enabled else TURN_RIGHT
    return action


def decide(
    action: int,
    aid: int,
    t: int,
    board: AdviceBoard | None,
    wait_enabled: bool,
    neg: Negotiator | None = None,
    pose=None,
    heard=(),
) -> int:
    """The action agent ``aid`` applies at tick ``t`` when its learner chose ``action``: the
    mediator's advice on ``board`` first (told to wait: it waits; steered, with its ``pose``:
    it turns toward its heading), then, with a negotiator, the yield to a neighbour with
    priority among the intents ``heard`` (told to go: it does not yield). The agent process,
    the learner host and the in-process runner all decide here."""
    told = board.told(aid, t) if board is not None else None
    a = advised(told, action, wait_enabled)
    if pose is not None and board is not None and board.steers:
        deg = board.heading(aid, t)
        if deg is not None:
            a = board.toward(pose[2], deg)
            board.steered += 1
    if neg is not None:
        a = neg.decide(pose, a, heard, told == "go")
    return a
