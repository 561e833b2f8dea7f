"""A world's whole state: the one table of its per-agent arrays (``AGENT_ARRAYS``: the spawner,
removal, checkpoints and the digest iterate it), its obstacles and area as the sensor and the
spawner read them (``Layout``), checkpoints (``to_state``, ``restore``) and the digest
(``digest_bytes``), each over the world's public attributes (``World`` calls them)."""

from __future__ import annotations

import hashlib
import math
from collections import namedtuple

import numpy as np

from fleet.wire.errors import ConfigError

__all__ = [
    "AGENT_ARRAYS",
    "OBSTACLE_ARRAYS",
    "Layout",
    "NEWER_ARRAYS",
    "digest_bytes",
    "empty_agent_arrays",
    "restore",
    "state_lists",
    "state_packed",
    "to_state",
]

#: Every per-agent array of a World, declared once: (name, dtype, columns, in the digest). A
#: new one is added here and nowhere else (its rows start at 0 unless the spawner sets them).
AGENT_ARRAYS = (
    ("pos", float, 2, True),  # centre, px
    ("turns", np.int64, 1, True),  # heading in turn steps, clockwise on screen
    ("start_pos", float, 2, True),  # where a leaver is put back
    ("start_turns", np.int64, 1, False),
    ("frozen", np.int64, 1, True),  # ticks left in a Wait
    ("colliding", bool, 1, True),  # at its last decision step
    ("respawned", bool, 1, False),  # since its last decision step
    ("bumped", bool, 1, False),  # its move cancelled (contact block) since its last decision step
    ("still", np.int64, 1, False),  # ticks in a row with a task, unmoved (fleet.world.jams)
    ("jammed", np.int64, 1, False),  # ticks in a row in the jam set (fleet.world.jams)
)
#: Per-agent arrays a checkpoint of an older fleet may lack (each starts at 0 then).
NEWER_ARRAYS = ("bumped", "still", "jammed")
#: The obstacles' arrays: (name, dtype).
OBSTACLE_ARRAYS = (("obs_xy", float), ("obs_r", float), ("obs_id", np.int64), ("obs_border", bool))

#: A world's obstacles and area as the sensor and the spawner read them (``World.layout``): the
#: obstacles' centres (n, 2) and radii, the width and the height. The world makes new obstacle
#: arrays whenever its obstacles change (it never writes into them), so a grid built over one
#: layout holds while the same arrays and size come back.
Layout = namedtuple("Layout", ["obs_xy", "obs_r", "width", "height"])


def empty_agent_arrays() -> dict:
    """Each per-agent array with no rows."""
    return {
        name: np.zeros((0, cols) if cols > 1 else 0, dtype=dtype) for name, dtype, cols, _ in AGENT_ARRAYS
    }


def state_lists(st: dict) -> dict:
    """A world state with numpy arrays, with each array turned into a plain list."""
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in st.items()}


def state_packed(st: dict) -> dict:
    """A world state whose arrays are numpy copies, with each array as {"dtype", "shape",
    "data" (bytes)}: a checkpoint written in a memcpy, read back exactly by ``from_state``."""

    def pack(v):
        a = np.ascontiguousarray(v, dtype=v.dtype.newbyteorder("<") if v.dtype.kind in "fi" else v.dtype)
        return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}

    return {k: pack(v) if isinstance(v, np.ndarray) else v for k, v in st.items()}


def _unpack(v, dtype):
    """An array of a world state: a list, or what ``state_packed`` made of it."""
    if isinstance(v, dict):
        if np.dtype(v["dtype"]).kind != np.dtype(dtype).kind:
            raise ValueError(f"an array of {v['dtype']}, expected {np.dtype(dtype).name}")
        return np.frombuffer(v["data"], dtype=v["dtype"]).reshape(v["shape"]).astype(dtype)
    return np.array(v, dtype=dtype)


def to_state(world, lists: bool = True) -> dict:
    """``world``'s whole state as plain lists (floats exact), for a checkpoint: obstacles,
    agents' poses, starts and Wait counters, the tick, the size.
    ``lists=False``: numpy copies instead (quick, for the world's checkpoint thread to
    pack with ``state_packed``)."""
    st = {
        "tick": world.tick,
        "width": world.width,
        "height": world.height,
        "next_obstacle_id": world.next_obstacle_id,
        "ids": list(world.ids),
        "departed": [[aid, p.tolist(), th] for aid, (p, th) in sorted(world.departed.items())],
    }
    if world.cargo is not None:
        st["cargo"] = world.cargo.to_state()
    for name, *_ in (*OBSTACLE_ARRAYS, *AGENT_ARRAYS):
        st[name] = getattr(world, name).copy()
    return state_lists(st) if lists else st


def restore(w, st: dict) -> None:
    """Set the state of ``w`` (a world just made with no agents) from ``to_state``'s output;
    ConfigError if it does not fit (the world's own index of its agents is its to rebuild)."""
    if "heading" in st and "turns" not in st:
        raise ConfigError(
            "a world checkpoint of fleet before 0.3 (headings in radians, not turn steps): "
            "start afresh (its runs do not replay on this version)"
        )
    try:
        w.tick = int(st["tick"])
        w.width, w.height = float(st["width"]), float(st["height"])
        w.next_obstacle_id = int(st["next_obstacle_id"])
        w.ids = [int(a) for a in st["ids"]]
        for name, dtype, *cols in (*OBSTACLE_ARRAYS, *AGENT_ARRAYS):
            if name in NEWER_ARRAYS and name not in st:
                setattr(w, name, np.zeros(len(w.ids), dtype=dtype))
                continue
            arr = _unpack(st[name], dtype)
            if name == "obs_xy" or (cols and cols[0] > 1):
                arr = arr.reshape(-1, 2)
            setattr(w, name, arr)
        w.departed = {int(a): (np.array(p, dtype=float), int(th)) for a, p, th in st["departed"]}
        if w.cargo is not None:
            w.cargo.restore(st["cargo"])
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"not a world checkpoint: {e}") from None
    n, k = len(w.ids), len(w.obs_r)
    if (
        any(len(getattr(w, a)) != n for a, *_ in AGENT_ARRAYS)
        or any(len(getattr(w, a)) != k for a in ("obs_xy", "obs_id", "obs_border"))
        or w.tick < 0
    ):
        raise ConfigError("not a world checkpoint: its arrays do not agree")
    side = 2 * w.config.agent_size
    if not all(math.isfinite(v) and side < v <= 100_000 for v in (w.width, w.height)):
        raise ConfigError(f"not a world checkpoint: a size of {w.width!r}x{w.height!r}")
    finite = all(np.isfinite(getattr(w, a)).all() for a in ("obs_xy", "obs_r", "pos", "start_pos"))
    lattice = all(((v >= 0) & (v < w.directions)).all() for v in (w.turns, w.start_turns)) and all(
        0 <= th < w.directions for _, th in w.departed.values()
    )
    if (
        not finite
        or not lattice
        or (k and not (w.obs_r > 0).all())
        or (n and ((w.frozen < 0).any() or (w.still < 0).any() or (w.jammed < 0).any()))
        or len(set(w.ids)) != n
        or any(a < 0 for a in w.ids)
    ):
        raise ConfigError("not a world checkpoint: a position, radius, heading or id that cannot be")


def digest_bytes(world) -> bytes:
    """Canonical bytes of ``world``'s whole state, for the run's digest."""
    h = hashlib.sha256()
    h.update(np.array([world.tick, world.width, world.height], dtype=np.float64).tobytes())
    for name, _ in OBSTACLE_ARRAYS:
        h.update(np.ascontiguousarray(getattr(world, name)).tobytes())
    order = np.argsort(np.array(world.ids, dtype=np.int64), kind="stable")
    h.update(np.array(world.ids, dtype=np.int64)[order].tobytes())
    for name, _, _, digested in AGENT_ARRAYS:  # (in the table's order, by agent id)
        if digested:
            h.update(np.ascontiguousarray(getattr(world, name)[order]).tobytes())
    if world.cargo is not None:  # (a world without bags: the same bytes as before)
        h.update(world.cargo.digest_bytes())
    return h.digest()
