"""The messages the world sends to viewers and recorders, built from its state: the same bytes
whichever runner sends them (the world process over Zenoh, or `fleet run --transport inproc`,
which records them). Pure: no I/O.
"""

from __future__ import annotations

from fleet.wire.messages import encode

#: Snapshots per simulated second (the dashboard's frame rate; every ``snapshot_every`` ticks).
SNAPSHOT_HZ = 10.0


def snapshot_every(tick_rate: float) -> int:
    """Ticks between two snapshots: about SNAPSHOT_HZ per simulated second."""
    return max(1, int(round(tick_rate / SNAPSHOT_HZ)))


def events_message(ev, decisions: dict, *, late: int = 0, miss: int = 0, rej: int = 0, obs: int = 0,
                   stale: int = 0, epoch: int | None = None) -> bytes:
    """One tick's ``events``: its ground truth (``TickEvents``), each decider's reward, and the
    world's counters so far."""
    extra = {} if epoch is None else {"e": epoch}
    return encode("events", t=ev.tick, dec=ev.decided, col=ev.collided, ent=ev.entered, left=ev.left, mv=ev.moved,
                  step=ev.step, rw=[decisions[a][1] if a in decisions else None for a in ev.decided],
                  late=late, miss=miss, rej=rej, obs=obs, alive=ev.present, stale=stale, **extra)


def snapshot_message(world, last_decision: dict, misses: dict | None = None, paused: bool = False) -> bytes:
    """A ``snapshot`` of ``world`` for viewers, with each agent's last action and reward."""
    snap = world.snapshot()
    ids = snap["agents"]["id"]
    snap["agents"]["action"] = [last_decision.get(a, (None, None))[0] for a in ids]
    snap["agents"]["reward"] = [last_decision.get(a, (None, None))[1] for a in ids]
    snap["agents"]["misses"] = [(misses or {}).get(a, 0) for a in ids]
    snap["paused"] = paused
    return encode("snapshot", **snap)


def cmdlog_message(tick: int, command: dict, reply: dict) -> bytes:
    """A ``cmdlog`` entry: a command the world applied before tick ``tick``, and its reply."""
    return encode("cmdlog", t=tick, cmd={k: v for k, v in command.items() if k not in ("v", "k")},
                  reply={k: v for k, v in reply.items() if k not in ("v", "k")})
