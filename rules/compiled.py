"""The compiled forms' switch: whether the rules' loops run compiled (numba), and how they compile.

Every rule family keeps a compiled form beside its scalar and array forms (the scan's bearings,
each approach's states and rewards); the world's scan (``fleet.world.kernel``) compiles its grids
and pairs the same way. numba is an optional extra (``pip install 'fleet[fast]'``) and costs a
process about 120 MiB and 2 s at its first compile (docs/performance.md), so the compiled forms
are off by default: ``FLEET_KERNEL=on`` in the environment turns them on for every world and env
of the process (and of the processes it starts), ``use(True)`` for this process.

numba compiles without fast-math here: no operation is fused (FMA) or reordered, so a compiled
loop gives the IEEE-754 result of each operation, the bits of the scalar and array forms.
"""

from __future__ import annotations

import importlib.util
import os

__all__ = ["AVAILABLE", "ENABLED", "enabled", "jit", "use"]


def _available() -> bool:
    """Whether numba is installed (imported only when a loop is first compiled)."""
    return importlib.util.find_spec("numba") is not None


#: Whether numba is installed.
AVAILABLE = _available()
#: Whether the compiled forms are on (FLEET_KERNEL=on, or ``use``).
ENABLED = AVAILABLE and os.environ.get("FLEET_KERNEL", "").lower() in ("on", "1", "yes", "numba")


def use(on: bool = True) -> bool:
    """Turn the compiled forms on or off for this process; whether they are on (they stay off
    without numba)."""
    global ENABLED
    ENABLED = bool(on) and AVAILABLE
    return ENABLED


def enabled() -> bool:
    """Whether the compiled forms are on now (``use`` may change it after an import)."""
    return ENABLED


_cache: dict = {}


def jit(fn, **options):
    """``fn`` compiled by numba (once per function and options; cached beside its file), without
    fast-math. ``options`` go to ``numba.njit`` (``inline="always"``, ``error_model="numpy"``)."""
    key = (fn, tuple(sorted(options.items())))
    got = _cache.get(key)
    if got is None:
        from numba import njit  # lazy: an optional extra, loaded by the first compiled loop

        inline = options.get("inline") == "always"
        kw = {"fastmath": False, **options}
        if not inline:
            kw.setdefault("cache", True)
        got = _cache[key] = njit(**kw)(fn)
    return got
