"""Every message of the fleet: its schema, and how it is encoded and checked (stdlib + msgpack).

Every message is a msgpack map carrying ``"v": SCHEMA_VERSION`` and ``"k": <kind>``;
``decode`` validates a message against its schema and raises ProtocolError, which receivers
count and drop. docs/protocol.md documents every kind. It stays free of numpy and zenoh, so
the lean agent process can import it.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any, Callable

import msgpack

from fleet.wire.actions import ACTIONS
from fleet.wire.errors import ProtocolError
from fleet.wire.flat import all_finite_f64, f64_bytes, f64_list  # noqa: F401 (the protocol's: re-exported)

__all__ = [
    "ADVICE_WINDOW",
    "Advice",
    "COMMANDS",
    "DONE_LINGER_S",
    "FLAG_BUMPED",
    "FLAG_RESPAWNED",
    "MAX_ADVICE_HOLD",
    "MAX_AGENTS",
    "MAX_AGENT_ID",
    "MAX_ARRAY",
    "MAX_EVENTS_BYTES",
    "MAX_FLAT",
    "MAX_IDS",
    "MAX_REWARD",
    "MAX_SCAN",
    "MAX_STATES",
    "MAX_STEP",
    "SCHEMAS",
    "SCHEMA_VERSION",
    "decode",
    "encode",
    "jam_fields",
]

SCHEMA_VERSION = 1

#: Flags of a sense message: put back at its start since its last scan; its last move
#: cancelled (``contact = "block"``: its bumper).
FLAG_RESPAWNED = 1
FLAG_BUMPED = 2

#: Most entries a scan may carry, and most ids in one events list: bounds for validation.
MAX_SCAN = 100_000
MAX_IDS = 1_000_000
MAX_AGENT_ID = 2**31 - 1
MAX_FLAT = 4_000_000  # entries of all the scans in one host message
MAX_AGENTS = 100_000  # agents in one world (WorldConfig's bound)
#: The largest well-formed ``events`` message: its nine id lists and its rewards for MAX_AGENTS
#: agents at msgpack's widest encodings (an id of at most MAX_AGENT_ID takes 5 bytes, a reward
#: 9), and its keys and counters. The monitor refuses a larger payload before copying it.
MAX_EVENTS_BYTES = MAX_AGENTS * (9 * 5 + 9) + 4096
MAX_STATES = 65_536  # states of one Q-table
MAX_REWARD = 1e9  # |reward|: far beyond Algorithm 2's and 3's, small enough that sums stay finite
MAX_STEP = 1e4  # px an agent moves in a tick
#: After its ``done``, the world's router stays up until its learners have left (their final
#: reports and checkpoints travel through it), for at most this many seconds (a stopped run: 2).
DONE_LINGER_S = 10.0


# --------------------------------------------------------------------------- checking
def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _nonneg_int(v: Any) -> bool:
    return _int(v) and 0 <= v < 2**62


# The list checks run at C speed (``map(type, ...)``, ``min``, ``max``, ``sum``): a host's
# message carries thousands of numbers per tick, and a Python-level check per element cost
# more than the learners' work. ``type`` and not ``isinstance``: a bool is not a number here.
_INT = {int}
_NUM = {int, float}


def _int_list(v: Any, lo: int, hi: int, most: int) -> bool:
    if not isinstance(v, list) or len(v) > most:
        return False
    if not v:
        return True
    return set(map(type, v)) <= _INT and lo <= min(v) and max(v) <= hi


def _finite_sum(v: list) -> bool:
    """All elements finite numbers (the caller checked their types): their sum is finite.
    A sum that overflows (elements near 1e308) is refused too, which no scan or reward is."""
    try:
        return math.isfinite(sum(v))
    except OverflowError:  # huge ints
        return False


def _num_list(v: Any, most: int) -> bool:
    if not isinstance(v, list) or len(v) > most:
        return False
    return not v or (set(map(type, v)) <= _NUM and _finite_sum(v))


def _ids(v: Any) -> bool:
    return _int_list(v, 0, MAX_AGENT_ID, MAX_IDS)


def _nums(v: Any) -> bool:
    return _num_list(v, MAX_SCAN)


def _counts(v: Any) -> bool:
    return _int_list(v, 0, MAX_SCAN, MAX_IDS)


def _flat(v: Any) -> bool:
    """Float64 little-endian bytes (msgpack bin), every value finite."""
    if not isinstance(v, bytes) or len(v) % 8 or len(v) > 8 * MAX_FLAT:
        return False
    return all_finite_f64(v)


def _nonneg_ints(v: Any) -> bool:
    """A list of non-negative integers (flags, states, steps, ticks) below 2**62."""
    return _int_list(v, 0, 2**62 - 1, MAX_IDS)


def _reward(v: Any) -> bool:
    return _num(v) and -MAX_REWARD <= v <= MAX_REWARD


def _bounded(v: list) -> bool:
    return not v or (-MAX_REWARD <= min(v) and max(v) <= MAX_REWARD)


def _rewards(v: Any) -> bool:
    return _num_list(v, MAX_IDS) and _bounded(v)


_NONE = type(None)


def _opt_rewards(v: Any) -> bool:
    if not isinstance(v, list) or len(v) > MAX_IDS:
        return False
    types = set(map(type, v))
    if _NONE in types:  # some rewards unknown: check the others
        v = [x for x in v if x is not None]
        types.discard(_NONE)
    return not v or (types <= _NUM and _finite_sum(v) and _bounded(v))


def _step(v: Any) -> bool:
    return _num(v) and 0 <= v <= MAX_STEP


def _states(v: Any) -> bool:
    return _int(v) and 0 < v <= MAX_STATES


def _actions(v: Any) -> bool:
    return _int_list(v, min(ACTIONS), max(ACTIONS), MAX_IDS)


def _hex64(v: Any) -> bool:
    return isinstance(v, str) and len(v) == 64 and all(c in "0123456789abcdef" for c in v)


def _digests(v: Any) -> bool:
    """SHA-256 digests back to back (msgpack bin)."""
    return isinstance(v, bytes) and len(v) % 32 == 0 and len(v) <= 32 * MAX_IDS


def _str(v: Any) -> bool:
    return isinstance(v, str) and len(v) <= 256


def _map(v: Any) -> bool:
    return isinstance(v, dict)


def _figures(v: Any, depth: int = 0) -> bool:
    """A small map of named figures (a scenario's bags: fleet.baggage.cargo): finite numbers or
    null, one level of nesting, at most 32 names."""
    if not isinstance(v, dict) or len(v) > 32:
        return False
    for k, x in v.items():
        if not _str(k):
            return False
        if isinstance(x, dict):
            if depth or not _figures(x, 1):
                return False
        elif x is not None and not _num(x):
            return False
    return True


def _goal(v: Any) -> bool:
    """A cart's goal reading: [bearing in [0, 360), distance >= 0], finite."""
    return (
        isinstance(v, list)
        and len(v) == 2
        and _num(v[0])
        and 0.0 <= v[0] < 360.0
        and _coord(v[1])
        and v[1] >= 0.0
    )


def _coord(v: Any) -> bool:
    return _num(v) and -1e7 <= v <= 1e7


def _pose(v: Any) -> bool:
    """Odometry: [x, y, heading in radians], finite."""
    return isinstance(v, list) and len(v) == 3 and all(_coord(x) for x in v)


def _bid(v: Any) -> bool:  # a cart's answer to a call: [station index, bag id, squared distance >= 0]
    return (
        isinstance(v, list)
        and len(v) == 3
        and _nonneg_int(v[0])
        and _nonneg_int(v[1])
        and _num(v[2])
        and 0.0 <= v[2] <= 1e15
    )


def _host_bid(v: Any) -> bool:  # a hosted cart's answer: [its id, station index, bag id, squared distance]
    return isinstance(v, list) and len(v) == 4 and _nonneg_int(v[0]) and v[0] <= MAX_AGENT_ID and _bid(v[1:])


def _placed(v: Any) -> bool:  # a board's bag or cart: [id, x, y]
    return isinstance(v, list) and len(v) == 3 and _nonneg_int(v[0]) and _coord(v[1]) and _coord(v[2])


def _job(v: Any) -> bool:  # a cart's task: 0 idle (it answers the stations' calls), 1 to a pickup, 2 loaded
    return _int(v) and v in (0, 1, 2)


def _list_of(check):
    """A list (at most MAX_IDS long) whose every element passes ``check``."""
    return lambda v: isinstance(v, list) and len(v) <= MAX_IDS and all(check(x) for x in v)


def _action(v: Any) -> bool:
    return _int(v) and v in ACTIONS


def _any(v: Any) -> bool:
    return True


#: kind -> {field: (check, required)}. Extra fields are ignored (newer peers may add some).
SCHEMAS: dict[str, dict[str, tuple[Callable[[Any], bool], bool]]] = {
    # world -> agent: the scan of one decision step
    # ``e`` (all of the world's tick messages): the world process's epoch, new each time a world
    # starts (or resumes from its checkpoint): receivers take its ticks afresh when it changes
    "sense": {
        "t": (_nonneg_int, True),
        "b": (_nums, True),
        "d": (_nums, True),
        "f": (_nonneg_int, False),
        "e": (_nonneg_int, False),
        "o": (_nonneg_int, False),
        "p": (_pose, False),
        # in a scenario with bags: the bearing and distance of the cart's next waypoint,
        # and its task (0 idle: it answers the stations' calls, 1 to a pickup, 2 loaded)
        "g": (_goal, False),
        "job": (_job, False),
    },
    # world (pickup station s) -> carts: the contract net's call for its oldest bag, answered in
    # tick t (fleet.wire.bids); then the bag given to the nearest answer, cart ``id``
    "call": {
        "t": (_nonneg_int, True),
        "s": (_nonneg_int, True),
        "bag": (_nonneg_int, True),
        "x": (_coord, True),
        "y": (_coord, True),
    },
    "award": {
        "t": (_nonneg_int, True),
        "s": (_nonneg_int, True),
        "bag": (_nonneg_int, True),
        "id": (_nonneg_int, True),
    },
    # world -> the mediator (--allocation mediator), for tick t: the oldest waiting bags, [bag, x, y] of
    # their pickup (as many as idle carts), and every idle cart, [id, x, y]; its answer,
    # [[bag, cart], ...], taken at t's end
    "board": {
        "t": (_nonneg_int, True),
        "bags": (_list_of(_placed), True),
        "carts": (_list_of(_placed), True),
    },
    "assign": {
        "t": (_nonneg_int, True),
        "to": (_list_of(lambda v: _int_list(v, 0, MAX_AGENT_ID, 2) and len(v) == 2), True),
    },
    # mediator -> agents: in each jam it saw, who goes and who waits, until a tick
    "advice": {
        "t": (_nonneg_int, True),
        "go": (_ids, True),
        "wait": (_ids, True),
        "until": (_nonneg_int, True),
        # a steering mediator's: agent ``to[i]`` heads for ``deg[i]`` degrees (0-359)
        "to": (_ids, False),
        "deg": (_nonneg_ints, False),
    },
    # agent -> the agents listening to its cell (negotiation): its claim for the next tick
    "intent": {
        "id": (_nonneg_int, True),
        "t": (_nonneg_int, True),
        "x": (_coord, True),
        "y": (_coord, True),
        "nx": (_coord, True),
        "ny": (_coord, True),
    },
    # agent -> world: the action for tick t, and for the monitor the reward and state
    "act": {
        "t": (_nonneg_int, True),
        "a": (_action, True),
        "r": (_reward, False),
        "s": (_nonneg_int, False),
        # an idle cart's answer to a station's call of tick t: [station, bag, squared distance]
        "bid": (_bid, False),
    },
    # world -> learner host: the scans of its deciding agents this tick (one message per host)
    # (scans flat, as float64 little-endian bytes: agent k's entries are the n[k] after those
    # of agents 0..k-1)
    # (in a scenario with bags, per agent as in ``sense``: its goal reading, its pose and its task)
    "hsense": {
        "t": (_nonneg_int, True),
        "ids": (_ids, True),
        "n": (_counts, True),
        "b": (_flat, True),
        "d": (_flat, True),
        "f": (_nonneg_ints, True),
        "e": (_nonneg_int, False),
        "o": (_counts, False),
        "g": (_list_of(_goal), False),
        "p": (_list_of(_pose), False),
        "job": (_list_of(_job), False),
    },
    # learner host -> world: its agents' actions for tick t (and rewards, states for viewers),
    # and its idle carts' answers to the stations' calls: [id, station, bag, squared distance]
    "hact": {
        "t": (_nonneg_int, True),
        "ids": (_ids, True),
        "a": (_actions, True),
        "r": (_rewards, True),
        "s": (_nonneg_ints, False),
        "bid": (_list_of(_host_bid), False),
    },
    # world -> monitor: ground truth of one tick (see monitor/metrics.py)
    # (``colo``: those of ``col`` with a static obstacle within the collision distance)
    "events": {
        "t": (_nonneg_int, True),
        "dec": (_ids, True),
        "col": (_ids, True),
        "colo": (_ids, False),
        "ent": (_ids, True),
        "left": (_ids, True),
        "mv": (_ids, True),
        "step": (_step, True),
        "rw": (_opt_rewards, True),
        "late": (_nonneg_int, True),
        "miss": (_nonneg_int, True),
        "rej": (_nonneg_int, True),
        "obs": (_nonneg_int, True),
        "alive": (_nonneg_int, True),
        "stale": (_nonneg_int, False),
        "e": (_nonneg_int, False),
        # contact and jams (fleet.world.jams), each only when it is not empty (absent: none):
        # ``blk`` the carts whose move was cancelled (contacts), ``stk`` the stuck carts, ``dl``
        # the deadlocks that first qualified this tick, ``dlk`` the deadlocked carts
        "blk": (_ids, False),
        "stk": (_ids, False),
        "dl": (_nonneg_int, False),
        "dlk": (_ids, False),
    },
    # world -> all: the end of the run
    "done": {
        "t": (_nonneg_int, True),
        "digest": (_str, True),
        "obs": (_nonneg_int, True),
        "border": (_nonneg_int, True),
        "late": (_nonneg_int, True),
        "rej": (_nonneg_int, True),
        "wall": (_num, True),
        "rss": (_num, True),
        "reason": (_str, True),
        "miss": (_nonneg_int, True),
        # a scenario's bags (fleet.baggage.cargo's figures)
        "bags": (_figures, False),
    },
    # agent -> monitor: learner state, periodically and at exit
    "report": {
        "steps": (_nonneg_int, True),
        "q": (_hex64, True),
        "coverage": (_nonneg_int, True),
        "rss": (_num, True),
        "final": (lambda v: isinstance(v, bool), True),
        "rej": (_nonneg_int, True),
        "t": (_nonneg_int, True),
        # its checkpoint was unreadable when it started: it learns afresh
        "lost": (lambda v: isinstance(v, bool), False),
        # with negotiation: intents sent, intents heard, yields (agent/negotiation.py)
        "neg": (lambda v: _int_list(v, 0, 2**62, 3) and len(v) == 3, False),
    },
    # learner host -> monitor: the reports of some of its learners (those due in one pass of its
    # loop, or all at the end), each entry one ``report``: learner k's Q digest is bytes
    # 32k..32k+31 of q; rss, final and rej are the process's
    "hreport": {
        "ids": (_ids, True),
        "steps": (_nonneg_ints, True),
        "q": (_digests, True),
        "coverage": (lambda v: _int_list(v, 0, MAX_STATES, MAX_IDS), True),
        "t": (_nonneg_ints, True),
        "rss": (_num, True),
        "final": (lambda v: isinstance(v, bool), True),
        "rej": (_nonneg_int, True),
        "lost": (_ids, False),
    },
    # world -> viewers
    "snapshot": {
        "tick": (_nonneg_int, True),
        "size": (_nums, True),
        "obstacles": (_map, True),
        "agents": (_map, True),
        "cargo": (_map, False),
    },
    # agent qtable reply (for viewers)
    "qtable": {
        "approach": (_str, True),
        "states": (_states, True),
        "q": (_nums, True),
        "visits": (lambda v: _int_list(v, 0, 2**62 - 1, MAX_STATES), True),
    },
    # agent -> recorders: its Q-table at a checkpoint (tick t), as ``qtable`` with the tick
    "checkpoint": {
        "t": (_nonneg_int, True),
        "approach": (_str, True),
        "states": (_states, True),
        "q": (_nums, True),
        "visits": (lambda v: _int_list(v, 0, 2**62 - 1, MAX_STATES), True),
    },
    # world -> recorders: a command it applied between ticks t-1 and t, and its reply
    "cmdlog": {"t": (_nonneg_int, True), "cmd": (_map, True), "reply": (_map, True)},
    # world config reply
    "config": {
        "world": (_map, True),
        "learner": (_map, True),
        "clock": (_str, True),
        "run": (_str, True),
        "duration": (lambda v: v is None or _num(v), False),
    },
    # command query payload and its reply
    "command": {
        "cmd": (_str, True),
        "x": (_num, False),
        "y": (_num, False),
        "r": (_num, False),
        "id": (_nonneg_int, False),
        "w": (_num, False),
        "h": (_num, False),
    },
    "reply": {"ok": (lambda v: isinstance(v, bool), True), "error": (_any, False), "result": (_any, False)},
    # monitor status reply
    "status": {"run": (_str, True), "tick": (_nonneg_int, True)},
}

COMMANDS = ("add_obstacle", "remove_obstacle", "resize", "pause", "resume", "stop")

#: The longest list a message of each kind may hold, refused by the parser itself before it
#: allocates anything (a forged list of millions costs nothing but its bytes).
MAX_ARRAY = {
    "sense": MAX_SCAN,
    "act": 16,
    "call": 16,
    "award": 16,
    "intent": 16,
    "advice": MAX_AGENTS,
    "board": MAX_AGENTS,
    "assign": MAX_AGENTS,
    "hsense": MAX_AGENTS,
    "hact": MAX_AGENTS,
    "events": MAX_AGENTS,
    "hreport": MAX_AGENTS,
    "done": 16,
    "report": 16,
    "qtable": 4 * MAX_STATES,
    "checkpoint": 4 * MAX_STATES,
    "cmdlog": 4096,
    "command": 16,
    "reply": 4096,
    "status": 64,
}


#: The ``advice`` message's fields (a mediator's, fleet.mediator; an agent's board,
#: fleet.agent.negotiation): the snapshot's tick, who goes, who waits, the last tick it holds,
#: and a steering mediator's headings: ``steer``, (id, heading in whole degrees) pairs.
#: The tick window of advice (the agents' AdviceBoard refuses the rest): its snapshot at most
#: ADVICE_WINDOW ticks from the listener's own tick, holding at most MAX_ADVICE_HOLD ticks.
ADVICE_WINDOW, MAX_ADVICE_HOLD = 250, 1250
Advice = namedtuple("Advice", ["t", "go", "wait", "until", "steer"], defaults=((),))


def jam_fields(blocked: list, stuck: list, deadlocks: int, deadlocked: list) -> dict:
    """The ``events`` message's contact and jam fields of a tick (``blk``, ``stk``, ``dl``,
    ``dlk``), each only if it is not empty: a tick without any has the bytes it had before."""
    out: dict = {}
    if blocked:
        out["blk"] = blocked
    if stuck:
        out["stk"] = stuck
    if deadlocks:
        out["dl"] = deadlocks
    if deadlocked:
        out["dlk"] = deadlocked
    return out


def encode(kind: str, **fields: Any) -> bytes:
    """A message of ``kind`` as msgpack bytes (the schema version is added)."""
    fields["v"] = SCHEMA_VERSION
    fields["k"] = kind
    return msgpack.packb(fields, use_bin_type=True)


def decode(kind: str, data: bytes) -> dict:
    """Parse and validate a message of ``kind``; ProtocolError says why it is refused."""
    try:
        m = msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            max_array_len=MAX_ARRAY.get(kind, MAX_IDS),
            max_map_len=256,
            max_str_len=1 << 16,
        )
    except ValueError as e:
        if "exceeds max" in str(e):
            raise ProtocolError(f"{kind}: a list or a text too long ({str(e)[:80]})") from None
        raise ProtocolError(f"{kind}: not msgpack ({type(e).__name__})") from None
    except Exception as e:
        raise ProtocolError(f"{kind}: not msgpack ({type(e).__name__})") from None
    if not isinstance(m, dict):
        raise ProtocolError(f"{kind}: not a map")
    if m.get("v") != SCHEMA_VERSION:
        raise ProtocolError(f"{kind}: schema version {m.get('v')!r}, expected {SCHEMA_VERSION}")
    if m.get("k") != kind:
        raise ProtocolError(f"{kind}: message of kind {m.get('k')!r}")
    for name, (check, required) in SCHEMAS[kind].items():
        if name not in m:
            if required:
                raise ProtocolError(f"{kind}: missing field {name!r}")
            continue
        if not check(m[name]):
            raise ProtocolError(f"{kind}: bad field {name!r}")
    if kind == "sense" and (len(m["b"]) != len(m["d"]) or m.get("o", 0) > len(m["b"])):
        raise ProtocolError("sense: bearings and distances differ in length, or more obstacles than entries")
    if kind == "hsense" and not (
        len(m["ids"]) == len(m["n"]) == len(m["f"])
        and len(m["b"]) == len(m["d"]) == 8 * sum(m["n"])
        and ("o" not in m or (len(m["o"]) == len(m["n"]) and all(o <= n for o, n in zip(m["o"], m["n"]))))
    ):
        raise ProtocolError(
            "hsense: ids, counts, flags, obstacle counts and the flat scans do not agree in length"
        )
    if kind == "hsense" and any(f in m and len(m[f]) != len(m["ids"]) for f in ("g", "p", "job")):
        raise ProtocolError("hsense: goals, poses or tasks do not pair with its ids")
    if kind == "advice" and not (
        ("to" in m) == ("deg" in m)
        and len(m.get("to", ())) == len(m.get("deg", ()))
        and all(d < 360 for d in m.get("deg", ()))
    ):
        raise ProtocolError("advice: its steering ids and headings (degrees, 0-359) do not pair")
    if kind == "board" and len(m["bags"]) > len(m["carts"]):  # (the world lists no more bags than idle carts)
        raise ProtocolError("board: more bags than idle carts")
    if kind == "hact" and not (
        len(m["ids"]) == len(m["a"]) == len(m["r"]) and ("s" not in m or len(m["s"]) == len(m["ids"]))
    ):
        raise ProtocolError("hact: ids, actions and rewards differ in length")
    if (
        kind == "hact"
        and "bid" in m
        and not (len(m["bid"]) <= len(m["ids"]) and {b[0] for b in m["bid"]} <= set(m["ids"]))
    ):
        raise ProtocolError("hact: an answer for a cart it did not act for")
    if kind == "hreport" and not (
        len(m["ids"]) == len(m["steps"]) == len(m["coverage"]) == len(m["t"])
        and len(m["q"]) == 32 * len(m["ids"])
    ):
        raise ProtocolError("hreport: ids, steps, digests, coverages and ticks differ in length")
    if kind == "events" and not (
        m["alive"] <= MAX_AGENTS
        and len(m["dec"]) <= m["alive"]
        and len(m["ent"]) <= len(m["col"]) <= len(m["dec"]) == len(m["rw"])
        and len(m.get("colo", ())) <= len(m["col"])
        and len(m["mv"]) <= m["alive"]
        and len(m["left"]) <= m["alive"]
        and len(m.get("stk", ())) <= m["alive"]
        # (a deadlocked cart was blocked this tick; a deadlock has a cart)
        and m.get("dl", 0) <= len(m.get("dlk", ())) <= len(m.get("blk", ())) <= m["alive"]
    ):
        raise ProtocolError("events: its lists do not fit the agents in the world")
    if kind in ("qtable", "checkpoint") and not (
        len(m["q"]) == 4 * m["states"] and len(m["visits"]) == m["states"]
    ):
        raise ProtocolError(f"{kind}: q and visits do not fit its states")
    if kind == "command" and m["cmd"] not in COMMANDS:
        raise ProtocolError(f"command: unknown command {m['cmd']!r}")
    return m
