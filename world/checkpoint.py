"""The world's checkpoint (``world-state.msgpack``, docs/formats.md): pure packing and unpacking.

A checkpoint is one msgpack map: ``v`` (1), ``run``, ``world`` (``World.to_state``, each array
as raw little-endian bytes) and ``counters`` (the tick gate's). ``take`` copies what is needed
in the tick loop (quick: numpy copies); ``pack`` builds the bytes, off the loop, in a writer
thread; ``restore`` checks everything and raises ConfigError naming what is wrong.
"""

from __future__ import annotations

import msgpack

from fleet.wire.errors import ConfigError
from fleet.world.sim import World, state_packed

VERSION = 1
#: The tick gate's counters a checkpoint carries, by their names in the file.
COUNTERS = {"late": "deadline_misses", "rejected": "rejected", "timeouts": "lockstep_timeouts",
            "late_arrivals": "late_arrivals", "stale": "stale"}


def take(run: str, world: World, gate) -> dict:
    """What a checkpoint holds, copied now (numpy copies: cheap enough for the tick loop)."""
    return {"v": VERSION, "run": run, "world": world.to_state(lists=False),
            "counters": {name: int(getattr(gate, attr)) for name, attr in COUNTERS.items()}}


def pack(st: dict) -> bytes:
    """The bytes of a checkpoint taken with ``take`` (the arrays as raw bytes: a memcpy)."""
    return msgpack.packb({**st, "world": state_packed(st["world"])}, use_bin_type=True)


def restore(data: bytes, run: str, config, gate) -> World:
    """The World of a checkpoint, its counters set on ``gate``; ConfigError if the bytes are
    not a checkpoint of ``run`` that fits ``config``."""
    try:
        st = msgpack.unpackb(data, raw=False)
    except Exception as e:  # noqa: BLE001 - a corrupt file, whatever the way
        raise ConfigError(f"not a world checkpoint ({type(e).__name__})") from None
    if not isinstance(st, dict) or st.get("run") != run:
        raise ConfigError(f"not a checkpoint of run {run}")
    if st.get("v") != VERSION:
        raise ConfigError(f"checkpoint version {st.get('v')!r}, this world reads {VERSION}")
    try:
        world = World.from_state(config, st["world"])
        counters = {attr: int(st["counters"][name]) for name, attr in COUNTERS.items()}
    except ConfigError:
        raise
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"not a world checkpoint: {type(e).__name__}: {e}") from None
    if any(v < 0 for v in counters.values()):
        raise ConfigError("not a world checkpoint: a negative counter")
    for attr, v in counters.items():
        setattr(gate, attr, v)
    return world
