"""The messages the world sends to viewers and recorders, built from its state: the same bytes
whichever runner sends them (the world process over Zenoh, or `fleet run --transport inproc`,
which records them). Pure: no I/O.
"""

from __future__ import annotations

import itertools
import operator

import msgpack

from fleet.wire.messages import SCHEMA_VERSION, encode, jam_fields

__all__ = [
    "SNAPSHOT_HZ",
    "cmdlog_message",
    "events_message",
    "events_row",
    "obstacle_count",
    "rewards_of",
    "snapshot_every",
    "snapshot_message",
]

#: Snapshots per simulated second (the dashboard's frame rate; every ``snapshot_every`` ticks).
SNAPSHOT_HZ = 10.0


def snapshot_every(tick_rate: float) -> int:
    """Ticks between two snapshots: about SNAPSHOT_HZ per simulated second."""
    return max(1, int(round(tick_rate / SNAPSHOT_HZ)))


def obstacle_count(world) -> int:
    """Random and user obstacles (not the border), counted once per layout."""
    key = (world.next_obstacle_id, world.n_obstacles)
    cached = getattr(world, "_outbox_count", None)
    if cached is None or cached[0] != key:
        cached = (key, int((~world.obs_border).sum()))  # portable: integers
        world._outbox_count = cached
    return cached[1]


def events_message(
    ev,
    decisions: dict,
    *,
    late: int = 0,
    miss: int = 0,
    rej: int = 0,
    obs: int = 0,
    stale: int = 0,
    epoch: int | None = None,
) -> bytes:
    """One tick's ``events``: its ground truth (``TickEvents``), each decider's reward, and the
    world's counters so far."""
    extra = jam_fields(ev.blocked, ev.stuck, ev.deadlocks, ev.deadlocked)
    if epoch is not None:
        extra["e"] = epoch
    return encode(
        "events",
        t=ev.tick,
        dec=ev.decided,
        col=ev.collided,
        colo=ev.by_obstacle,
        ent=ev.entered,
        left=ev.left,
        mv=ev.moved,
        step=ev.step,
        rw=rewards_of(ev.decided, decisions),
        late=late,
        miss=miss,
        rej=rej,
        obs=obs,
        alive=ev.present,
        stale=stale,
        **extra,
    )


def events_row(ev, decisions: dict, obs: int) -> list:
    """One tick's ``events`` as the in-process recorder's row (``fleet.recording.recorder``'s
    ``events_from_row`` encodes it, to the bytes ``events_message`` gives with no late, missed,
    rejected or stale action): [t, dec, col, ent, left, mv, step, rw, obs, alive, colo, blk, stk,
    dl, dlk]."""
    return [
        ev.tick,
        ev.decided,
        ev.collided,
        ev.entered,
        ev.left,
        ev.moved,
        ev.step,
        rewards_of(ev.decided, decisions),
        obs,
        ev.present,
        ev.by_obstacle,
        ev.blocked,
        ev.stuck,
        ev.deadlocks,
        ev.deadlocked,
    ]


_UNDECIDED = (None, None)
_reward = operator.itemgetter(1)


def rewards_of(ids: list, decisions: dict) -> list:
    """The reward of each of ``ids`` in ``decisions`` ({id: (action, reward)}), None if none."""
    return list(map(_reward, map(decisions.get, ids, itertools.repeat(_UNDECIDED))))  # (at C speed)


def snapshot_message(world, last_decision: dict, misses: dict | None = None, paused: bool = False) -> bytes:
    """A ``snapshot`` of ``world`` for viewers, with each agent's last action and reward: the
    bytes ``encode("snapshot", ...)`` gives, with the obstacles' part packed once per layout."""
    snap = world.snapshot()
    ids = snap["agents"]["id"]
    last = list(map(last_decision.get, ids, [_UNDECIDED] * len(ids)))
    snap["agents"]["action"] = [x[0] for x in last]
    snap["agents"]["reward"] = [x[1] for x in last]
    snap["agents"]["misses"] = list(map(misses.get, ids, [0] * len(ids))) if misses else [0] * len(ids)
    obstacles = snap["obstacles"]
    cached = getattr(world, "_outbox_obstacles", None)
    if cached is None or cached[0] is not obstacles:  # (the world rebuilds that dict when they change)
        cached = (obstacles, msgpack.packb(obstacles, use_bin_type=True))
        world._outbox_obstacles = cached
    pk = msgpack.Packer(use_bin_type=True)
    fields = {
        "tick": snap["tick"],
        "size": snap["size"],
        "agents": snap["agents"],
        "paused": paused,
        "v": SCHEMA_VERSION,
        "k": "snapshot",
    }
    if "cargo" in snap:  # (a scenario's stations and bags)
        fields["cargo"] = snap["cargo"]
    out = [pk.pack_map_header(len(fields) + 1), pk.pack("obstacles"), cached[1]]
    for k, v in fields.items():
        out += [pk.pack(k), pk.pack(v)]
    return b"".join(out)


def cmdlog_message(tick: int, command: dict, reply: dict) -> bytes:
    """A ``cmdlog`` entry: a command the world applied before tick ``tick``, and its reply."""
    return encode(
        "cmdlog",
        t=tick,
        cmd={k: v for k, v in command.items() if k not in ("v", "k")},
        reply={k: v for k, v in reply.items() if k not in ("v", "k")},
    )
