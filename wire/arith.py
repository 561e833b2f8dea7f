"""Arithmetic that every IEEE-754 machine rounds the same way: the simulation's trigonometry.

The promise "same seed, same run" holds across machines only if every operation on the
simulation's path is one that IEEE-754 defines to the bit: + - * / and sqrt (correctly
rounded), comparisons, abs, floor, fmod (exact). libm's and numpy's sin, cos, atan2 and
hypot are not among them: their last bit depends on the library and on the CPU's vector
units (docs/protocol.md, "Arithmetic"). So the simulation uses only what this module gives:

- ``turn_table(n)``: the cosine and sine of the n directions ``k * 360/n`` degrees, each
  correctly rounded, computed once with integer arithmetic (the world's headings live on
  this lattice: an agent turns by whole steps);
- ``cos_sin_deg`` and ``atan2_deg``: exact range reductions, a table of correctly rounded
  values (every whole degree; atan at every k / 256), then a short series of fixed length.
  Written once for one float (the lean agent process, which has no numpy) and once for
  arrays (``ArrayMath``, given the numpy module, in place), with the same operations in the
  same order: a test feeds both the same values and compares the bits.

Accuracy: within a few ulp of the true values (tested against numpy's); what matters here is
that the bits are the same everywhere, not that they are the closest double.

Stdlib only; numpy is passed in by its callers (the contract package imports no numpy).
"""

from __future__ import annotations

import functools
import math

__all__ = [
    "ATAN_A3",
    "ATAN_A5",
    "ATAN_STEP",
    "ATAN_STEPS",
    "ATAN_TABLE",
    "ArrayMath",
    "COS_C2",
    "COS_C4",
    "COS_C6",
    "D2R",
    "DEG_COS",
    "DEG_SIN",
    "MAX_DIRECTIONS",
    "R2D",
    "SIN_S3",
    "SIN_S5",
    "SIN_S7",
    "atan2_deg",
    "cos_sin_deg",
    "directions_of",
    "exact_cos_sin",
    "turn_table",
]

#: 180 / pi and pi / 180, as the doubles nearest to them.
R2D = 57.29577951308232
D2R = 0.017453292519943295

#: Largest number of heading directions a world may have (a turn step of 0.1 degree).
MAX_DIRECTIONS = 3600


# ------------------------------------------------------------------ exact constants
_BITS = 256  # fixed-point bits of the integer series: far below a double's last bit


@functools.lru_cache(maxsize=1)
def _pi_fixed() -> int:
    """pi * 2^_BITS, by Machin's formula in integers (16 atan(1/5) - 4 atan(1/239))."""
    one = 1 << (_BITS + 16)

    def atan_inv(x: int) -> int:
        total, term, k, x2 = 0, one // x, 1, x * x
        sign = 1
        while term:
            total += sign * (term // k)
            term //= x2
            k += 2
            sign = -sign
        return total

    return (16 * atan_inv(5) - 4 * atan_inv(239)) >> 16


def _cos_sin_fixed(num: int, den: int) -> tuple[int, int]:
    """cos and sin of the angle (num / den) * pi / 4, |num / den| <= 1, as integers * 2^-_BITS."""
    scale = 1 << _BITS
    x = _pi_fixed() * num // (4 * den)
    c = s = 0
    term, k = scale, 0  # x^k / k!
    while term:
        if k % 4 == 0:
            c += term
        elif k % 4 == 1:
            s += term
        elif k % 4 == 2:
            c -= term
        else:
            s -= term
        k += 1
        term = term * x // (scale * k)
    return c, s


def exact_cos_sin(k: int, n: int) -> tuple[float, float]:
    """The cosine and sine of ``k * 360 / n`` degrees, each the double nearest to it (up to
    a 2^-250 error of the series, far from any rounding boundary a double can hit). The
    angle is first brought into one octant with exact integer steps, so 0, 90, 180 and 270
    degrees give exactly 0 and +-1."""
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    k %= n
    # k / n of a turn = q / 4 + r / (4 n), |r| <= n / 2: quadrant q, residual angle r pi / (2 n)
    q = (8 * k + n) // (2 * n)  # round(4 k / n)
    r = 4 * k - q * n
    q %= 4
    if r == 0:  # a right angle: exactly 0 (unsigned) and +-1
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[q]
    scale = 1 << _BITS
    ci, si = _cos_sin_fixed(2 * r, n)  # (2 r / n) * pi / 4 = r pi / (2 n)
    c, s = ci / scale, si / scale  # (int / int: correctly rounded)
    return ((c, s), (-s, c), (-c, -s), (s, -c))[q]


@functools.lru_cache(maxsize=16)
def turn_table(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(cos, sin) of the ``n`` directions ``k * 360 / n`` degrees, k = 0..n-1, correctly
    rounded: the world's headings and the learners' turns read their vectors here."""
    if not 1 <= n <= MAX_DIRECTIONS:
        raise ValueError(f"directions must be in 1-{MAX_DIRECTIONS}, got {n}")
    pairs = [exact_cos_sin(k, n) for k in range(n)]
    return tuple(p[0] for p in pairs), tuple(p[1] for p in pairs)


def directions_of(turn_deg: float) -> int:
    """How many turn steps of ``turn_deg`` degrees make a full turn; ValueError unless a whole
    number of them (3 to MAX_DIRECTIONS) does, to 1e-9 of a degree."""
    if not (isinstance(turn_deg, (int, float)) and math.isfinite(turn_deg) and turn_deg > 0):
        raise ValueError(f"a turn step must be a positive number of degrees, got {turn_deg!r}")
    n = round(360.0 / turn_deg)
    if not (3 <= n <= MAX_DIRECTIONS) or abs(n * turn_deg - 360.0) > 1e-9:
        raise ValueError(
            f"a turn step must divide 360 degrees into 3 to {MAX_DIRECTIONS} equal steps "
            f"(10 gives 36), got {turn_deg!r}"
        )
    return n


@functools.lru_cache(maxsize=1)
def _atan_table() -> tuple[float, ...]:
    """atan(k / ATAN_STEPS) in radians, k = 0..ATAN_STEPS, each the double nearest to it: two
    half-angle reductions in fixed point (atan x = 2 atan(x / (1 + sqrt(1 + x^2))), with the
    integer square root), then the series."""
    scale = 1 << _BITS
    out = []
    for k in range(ATAN_STEPS + 1):
        x = k * scale // ATAN_STEPS
        for _ in range(2):
            x = x * scale // (scale + math.isqrt(scale * scale + x * x))
        total, power, i, x2 = 0, x, 0, x * x
        while power:
            total += (power // (2 * i + 1)) * (1 if i % 2 == 0 else -1)
            power = power * x2 // (scale * scale)
            i += 1
        out.append(4 * total / scale)
    return tuple(out)


@functools.lru_cache(maxsize=1)
def _degree_table() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """cos and sin of every whole degree 0..360, correctly rounded (``turn_table(360)`` and
    its first entry again at 360)."""
    c, s = turn_table(360)
    return c + c[:1], s + s[:1]


# ------------------------------------------------------------------ the polynomials
#: The arctangent's table steps: t in [0, 1] is split at the nearest k / ATAN_STEPS.
ATAN_STEPS = 256
# Taylor coefficients, each the double nearest to it (Python rounds the literal quotients
# correctly); residuals are within half a degree (sin, cos) or 1/512 (atan), where these few
# terms reach below half an ulp.
SIN_S3, SIN_S5, SIN_S7 = -1 / 6, 1 / 120, -1 / 5040
COS_C2, COS_C4, COS_C6 = -1 / 2, 1 / 24, -1 / 720
ATAN_A3, ATAN_A5 = -1 / 3, 1 / 5
ATAN_STEP = 1 / ATAN_STEPS  # (exact: a power of two)


# ------------------------------------------------------------------ one value
def cos_sin_deg(a: float) -> tuple[float, float]:
    """(cos a, sin a) of ``a`` degrees (finite), with only exactly rounded operations: ``a``
    is taken modulo 360 (fmod: exact), split into a whole degree k (exactly rounded table)
    and a residual x within half a degree (exact, by Sterbenz's lemma), whose short series
    are combined with the table by the angle-sum formulas."""
    a = a % 360.0
    k = math.floor(a + 0.5)
    x = (a - k) * D2R
    z = x * x
    s = x + x * (z * (SIN_S3 + z * (SIN_S5 + z * SIN_S7)))
    c = 1.0 + z * (COS_C2 + z * (COS_C4 + z * COS_C6))
    cos_k, sin_k = DEG_COS[k], DEG_SIN[k]
    return cos_k * c - sin_k * s, sin_k * c + cos_k * s


def atan2_deg(y: float, x: float) -> float:
    """The angle of the vector (x, y) in degrees, in [-180, 180], with only exactly rounded
    operations; 0.0 for (0, 0) and for y = 0, x > 0, whatever the zeros' signs. The ratio t
    of the smaller to the larger component is split at the nearest k / 256 (exactly rounded
    table of atan(k / 256)) and the rest, atan((t - c) / (1 + t c)), is a short series."""
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    t = ax / ay if swap else ay / (ax if ax != 0.0 else 1.0)
    k = math.floor(t * ATAN_STEPS + 0.5)
    c = k * ATAN_STEP
    u = (t - c) / (1.0 + t * c)
    z = u * u
    r = (ATAN_TABLE[k] + (u + u * (z * (ATAN_A3 + z * ATAN_A5)))) * R2D
    if swap:
        r = 90.0 - r
    if x < 0.0:
        r = 180.0 - r
    return -r if y < 0.0 else r


DEG_COS, DEG_SIN = _degree_table()
ATAN_TABLE = _atan_table()


# ------------------------------------------------------------------ arrays
class ArrayMath:
    """``cos_sin_deg`` and ``atan2_deg`` over float64 arrays, to the bit: the same operations
    in the same order (a test compares every bit), written in place to spare temporaries.
    ``np``: the numpy module (the contract package does not import it)."""

    def __init__(self, np) -> None:
        self.np = np
        self.deg_cos, self.deg_sin = np.array(DEG_COS), np.array(DEG_SIN)
        self.atan = np.array(ATAN_TABLE)
        self.atan_at = np.arange(ATAN_STEPS + 1) * ATAN_STEP  # k / 256, each exact: the table's points

    def cos_sin_deg(self, a):
        np = self.np
        a = np.remainder(a, 360.0)
        k = np.floor(a + 0.5)
        x = a - k
        x *= D2R
        ki = k.astype(np.int64)
        z = x * x
        s = z * SIN_S7
        s += SIN_S5
        s *= z
        s += SIN_S3
        s *= z
        s *= x
        s += x
        c = z * COS_C6
        c += COS_C4
        c *= z
        c += COS_C2
        c *= z
        c += 1.0
        cos_k, sin_k = self.deg_cos[ki], self.deg_sin[ki]
        cos = cos_k * c
        cos -= sin_k * s
        sin = sin_k * c
        sin += cos_k * s
        return cos, sin

    def octant(self, x, y):
        """(the angle of (|x|, |y|) folded into [0, 45] degrees, whether it was folded (|y| >
        |x|), whether the point is the origin): atan2_deg's common part, the same operations in
        the same order as the scalar form's (the table's index rounded by truncation, which is
        floor for t >= 0, and its point k / 256 read from a table: the same exact values)."""
        np = self.np
        ax, ay = np.abs(x), np.abs(y)
        swap = ay > ax
        hi = np.maximum(ax, ay)  # (the larger: ay where swap; finite values, so no NaN to differ on)
        t = np.minimum(ax, ay)
        origin = hi == 0.0
        np.maximum(hi, 5e-324, out=hi)  # (0 where both are 0, and then t is 0: 0 / 5e-324 = 0 / 1)
        t /= hi
        k = t * ATAN_STEPS
        k += 0.5
        ki = k.astype(np.int64)  # floor(t * 256 + 0.5)
        c = self.atan_at[ki]
        u = t - c
        c *= t
        c += 1.0
        u /= c
        z = u * u
        p = z * ATAN_A5
        p += ATAN_A3
        p *= z
        p *= u
        p += u
        r = self.atan[ki]
        r += p
        r *= R2D
        return r, swap, origin

    def atan2_deg(self, y, x):
        np = self.np
        r, swap, _ = self.octant(x, y)
        np.subtract(90.0, r, out=r, where=swap)
        np.subtract(180.0, r, out=r, where=x < 0.0)
        np.negative(r, out=r, where=y < 0.0)
        return r
