"""The sensor's geometry: where a point lies as a body sees it, its bearing and its distance.

A bearing is measured clockwise from the body's heading (screen coordinates: x to the right, y
down, so a growing angle turns clockwise), in [0, 360), by the portable arctangent of
``fleet.wire.arith``; a point exactly at the body's centre has bearing 0 (atan2 of two zeros is
defined by no geometry, only by the zeros' signs). The world's scan, a cart's goal reading and a
neighbour's reading in negotiation all read points this way.

Three forms of one rule, the same operations in the same order, so the same bits:

- ``bearing_deg`` and ``reading``: one point (pure Python: the lean agent process and the
  world's goal readings);
- ``bearings``: many points over numpy arrays (the world's numpy scan);
- ``bearings_loop``: the compiled scan's loops (``fleet.world.kernel``; numba, without
  fast-math), which also run as plain Python.

tests/rules/test_forms.py feeds the three the same offsets and headings and compares every bit.
"""

from __future__ import annotations

import math

from fleet.wire.arith import (
    ATAN_A3,
    ATAN_A5,
    ATAN_STEP,
    ATAN_STEPS,
    ATAN_TABLE,
    R2D,
    ArrayMath,
    atan2_deg,
)

__all__ = ["bearing_deg", "bearings", "bearings_loop", "compiled_bearings", "reading"]


# --------------------------------------------------------------------------- one point
def bearing_deg(dx: float, dy: float, heading_deg: float) -> float:
    """The bearing of the offset (dx, dy) from a body heading ``heading_deg`` (degrees, in
    [0, 360)), in [0, 360): atan2 less the heading, wrapped; 0 on the point itself."""
    if dx == 0.0 and dy == 0.0:
        return 0.0
    # in (-540, 180]
    b = atan2_deg(dy, dx) - heading_deg
    if b < 0.0:
        b += 360.0
    if b < 0.0:
        b += 360.0
    return 0.0 if b >= 360.0 else b


def reading(dx: float, dy: float, heading_deg: float) -> list[float]:
    """[bearing, centre distance] of the offset (dx, dy) from a body heading ``heading_deg``."""
    return [bearing_deg(dx, dy, heading_deg), math.sqrt(dx * dx + dy * dy)]


# --------------------------------------------------------------------------- arrays
_ARRAY_MATH: list = []


def _array_math() -> ArrayMath:
    if not _ARRAY_MATH:
        import numpy  # lazy: the lean agent process imports this module without numpy

        _ARRAY_MATH.append(ArrayMath(numpy))
    return _ARRAY_MATH[0]


def bearings(dx, dy, heading):
    """``bearing_deg`` of each element (float64 arrays; ``heading`` one per element, in [0,
    360)), to the bit, in few numpy calls (a small fleet's scan pays per call, not per element).

    ``atan2_deg(dy, dx) - heading`` lies in [-540, 180]; it is wrapped to [0, 360) as the scalar
    form wraps it, 0.0 on the point itself. Masks are put with ``putmask`` (the new values
    computed everywhere, kept where the mask says). No -0.0 needs mending: ``0.0 - r`` negates
    +0.0 to +0.0, which the subtraction of a heading then treats as the scalar form's -0.0.
    """
    math_ = _array_math()
    put = math_.np.putmask
    r, swap, at_centre = math_.octant(dx, dy)
    put(r, swap, 90.0 - r)
    put(r, dx < 0.0, 180.0 - r)
    put(r, dy < 0.0, 0.0 - r)
    # in [-540, 180], never -0.0 (+0.0 - +0.0 is +0.0)
    r -= heading
    put(r, r < 0.0, r + 360.0)
    # (under -360 before: once more)
    put(r, r < 0.0, r + 360.0)
    put(r, (r >= 360.0) | at_centre, 0.0)
    return r


# --------------------------------------------------------------------------- compiled
def bearings_loop(b, ey, eh, m, atan, kf, p) -> None:
    """``bearing_deg`` of the first ``m`` entries, operation for operation, in place: each
    entry's offset x in ``b`` (its bearing written there), its y in ``ey``, its heading in
    ``eh``; ``atan`` is ``ATAN_TABLE`` as an array, ``kf`` and ``p`` scratch of ``m`` entries.

    Three plain loops rather than one call per entry, so that the compiler can run the first
    and the last four entries at a time (SIMD; the table's lookup, alone in the middle loop,
    would stop it: docs/performance.md). The same operations on the same operands: the smaller
    magnitude over the larger, which is zero only when both are (then a divisor of 1 is taken
    and the bearing is 0, as the scalar form returns 0 there)."""
    for j in range(m):
        ax, ay = abs(b[j]), abs(ey[j])
        swap = ay > ax
        num = ax if swap else ay
        den = ay if swap else ax
        den = 1.0 if den == 0.0 else den
        t = num / den
        k = math.floor(t * ATAN_STEPS + 0.5)
        # (k a small integer: the product is the scalar form's int k times ATAN_STEP)
        c = k * ATAN_STEP
        u = (t - c) / (1.0 + t * c)
        z = u * u
        kf[j] = k
        p[j] = u + u * (z * (ATAN_A3 + z * ATAN_A5))
    for j in range(m):
        kf[j] = atan[int(kf[j])]
    for j in range(m):
        dx, dy = b[j], ey[j]
        ax, ay = abs(dx), abs(dy)
        r = (kf[j] + p[j]) * R2D
        r = 90.0 - r if ay > ax else r
        r = 180.0 - r if dx < 0.0 else r
        r = -r if dy < 0.0 else r
        r = r - eh[j]
        r = r + 360.0 if r < 0.0 else r
        r = r + 360.0 if r < 0.0 else r
        b[j] = 0.0 if (r >= 360.0 or (ax == 0.0 and ay == 0.0)) else r


_ATAN_ARRAY: list = []


def atan_array():
    """``ATAN_TABLE`` as a float64 array, the table ``bearings_loop`` reads (made once)."""
    if not _ATAN_ARRAY:
        import numpy  # lazy: the lean agent process imports this module without numpy

        _ATAN_ARRAY.append(numpy.array(ATAN_TABLE))
    return _ATAN_ARRAY[0]


def compiled_bearings():
    """``bearings_loop`` compiled (numba; no division's check, so that its loops run four
    entries at a time: a divisor is never 0)."""
    from fleet.rules.compiled import jit  # lazy: the compiled forms' switch loads numba

    return jit(bearings_loop, error_model="numpy")
