"""The world's checkpoint (``world-state.msgpack``, docs/formats.md): pure packing and unpacking.

A checkpoint is one msgpack map: ``v`` (1), ``run``, ``world`` (``World.to_state``, each array
as raw little-endian bytes) and ``counters`` (the tick gate's). ``take`` copies what is needed
in the tick loop (quick: numpy copies); ``pack`` builds the bytes, off the loop, in a writer
thread; ``restore`` checks everything and raises ConfigError naming what is wrong.
``Checkpointer`` puts them together for the world process: a file, and a writer thread.
"""

from __future__ import annotations

import threading
from pathlib import Path

import msgpack

from fleet.runtime import atomic_write
from fleet.wire.errors import ConfigError
from fleet.world.sim import World, state_packed

__all__ = [
    "COUNTERS",
    "Checkpointer",
    "VERSION",
    "pack",
    "restore",
    "take",
]

VERSION = 1
#: The tick gate's counters a checkpoint carries, by their names in the file.
COUNTERS = {
    "late": "deadline_misses",
    "rejected": "rejected",
    "timeouts": "lockstep_timeouts",
    "late_arrivals": "late_arrivals",
    "stale": "stale",
}


def take(run: str, world: World, gate) -> dict:
    """What a checkpoint holds, copied now (numpy copies: cheap enough for the tick loop)."""
    return {
        "v": VERSION,
        "run": run,
        "world": world.to_state(lists=False),
        "counters": {name: int(getattr(gate, attr)) for name, attr in COUNTERS.items()},
    }


def pack(st: dict) -> bytes:
    """The bytes of a checkpoint taken with ``take`` (the arrays as raw bytes: a memcpy)."""
    return msgpack.packb({**st, "world": state_packed(st["world"])}, use_bin_type=True)


def restore(data: bytes, run: str, config, gate) -> World:
    """The World of a checkpoint, its counters set on ``gate``; ConfigError if the bytes are
    not a checkpoint of ``run`` that fits ``config``."""
    try:
        st = msgpack.unpackb(data, raw=False)
    except Exception as e:  # a corrupt file, whatever the way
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


class Checkpointer:
    """The world process's checkpoint file ``path``: taken in the tick loop, written by a
    thread (atomically, so a crash leaves the last one)."""

    def __init__(self, path: Path, run: str) -> None:
        self.path, self.run = Path(path), run
        self._writer: threading.Thread | None = None

    def load(self, config, gate) -> World | None:
        """The World of the last checkpoint (None: there is none); ConfigError if it is unusable."""
        if not self.path.exists():
            return None
        try:
            return restore(self.path.read_bytes(), self.run, config, gate)
        except OSError as e:
            raise ConfigError(f"cannot resume from {self.path}: {e.strerror}") from None
        except ConfigError as e:
            raise ConfigError(f"cannot resume from {self.path}: {e}") from None

    def save(self, world: World, gate, background: bool = False) -> None:
        """Checkpoint now. ``background``: the caller only copies the state and a thread
        writes it (skipped while the last write is still going)."""
        if self._writer is not None and self._writer.is_alive():
            if background:
                return
            self._writer.join()
        st = take(self.run, world, gate)
        if not background:
            atomic_write(self.path, pack(st))
            return
        self._writer = threading.Thread(
            target=lambda: atomic_write(self.path, pack(st)), name="world-ckpt", daemon=True
        )
        self._writer.start()
