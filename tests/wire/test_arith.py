"""The portable arithmetic: exact tables, accurate polynomials, and the scalar and array forms
giving the same bits on every value (the simulation's "same seed, same run" rests on it)."""

import math
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.wire import arith
from fleet.wire.arith import ArrayMath, atan2_deg, cos_sin_deg, directions_of, exact_cos_sin, turn_table

AM = ArrayMath(np)


def _decimal_cos_sin(k: int, n: int) -> tuple[float, float]:
    """cos and sin of k * 360 / n degrees by Decimal's series at 60 digits, rounded once."""
    getcontext().prec = 60
    pi = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
    x = 2 * pi * k / n

    def series(first, power):  # sum of (-1)^i x^(power + 2i) / (power + 2i)!
        total, term, i = Decimal(0), first, power
        while abs(term) > Decimal(10) ** -58:
            total += term
            term = -term * x * x / ((i + 1) * (i + 2))
            i += 2
        return total

    c, s = series(Decimal(1), 0), series(x, 1)
    return float(c), float(s)


@pytest.mark.parametrize("n", [36, 360, 72, 8, 3])
def test_the_turn_table_is_correctly_rounded(n):
    cos_t, sin_t = turn_table(n)
    for k in range(n):
        want = _decimal_cos_sin(k, n)
        if k * 4 % n == 0:  # a multiple of 90 degrees: exactly 0 and +-1
            want = tuple(float(round(v)) for v in want)
        assert (cos_t[k], sin_t[k]) == want, (k, n)


def test_right_angles_are_exact_and_unsigned_zero():
    c, s = turn_table(36)
    assert (c[0], s[0], c[9], s[9], c[18], s[18], c[27], s[27]) == (1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, -1.0)
    assert all(math.copysign(1.0, v) == 1.0 for v in (s[0], c[9], s[18], c[27]))  # +0.0, not -0.0


def test_the_arctangent_table_is_correctly_rounded():
    getcontext().prec = 60
    for k in range(arith.ATAN_STEPS + 1):
        x = Fraction(k, arith.ATAN_STEPS)
        # Decimal has no atan: the series of atan(x) after two half-angle reductions, at 60 digits
        t = Decimal(x.numerator) / Decimal(x.denominator)
        for _ in range(2):
            t = t / (1 + (1 + t * t).sqrt())
        total, power, i = Decimal(0), t, 0
        while abs(power) > Decimal(10) ** -58:
            total += power / (2 * i + 1) * (1 if i % 2 == 0 else -1)
            power *= t * t
            i += 1
        assert arith.ATAN_TABLE[k] == float(4 * total), k


@pytest.mark.parametrize("turn,n", [(10.0, 36), (10, 36), (7.5, 48), (0.1, 3600), (120.0, 3), (45.0, 8)])
def test_directions_of_a_turn_step(turn, n):
    assert directions_of(turn) == n


@pytest.mark.parametrize("turn", [7.0, 0.0, -10.0, 180.0, 0.05, float("nan"), float("inf"), "10"])
def test_a_turn_step_that_does_not_divide_360_is_refused(turn):
    with pytest.raises(ValueError, match="turn step"):
        directions_of(turn)


def test_the_polynomials_are_accurate():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1000.0, 1000.0, 20_000)
    c, s = AM.cos_sin_deg(a)
    r = np.radians(np.remainder(a, 360.0))  # (reduced first: radians of a large angle lose bits)
    # within 1e-15: a few ulp of 1, the reference's own rounding of r (up to 4.4e-16) included
    assert np.abs(c - np.cos(r)).max() < 1e-15 and np.abs(s - np.sin(r)).max() < 1e-15
    y, x = rng.uniform(-150.0, 150.0, (2, 20_000))
    got, want = AM.atan2_deg(y, x), np.degrees(np.arctan2(y, x))
    assert (np.abs(got - want) <= 3 * np.spacing(np.abs(want))).all()


EDGES = [
    0.0,
    -0.0,
    1e-310,
    -1e-310,
    5e-324,
    1e-300,
    0.5,
    0.49999999999999994,
    44.99999999999999,
    45.0,
    89.99999999999999,
    90.0,
    135.0,
    180.0,
    269.99999999999994,
    270.0,
    359.99999999999994,
    360.0,
    720.0,
    -90.0,
    1e300,
    -1e300,
    1e16,
]


def _bits(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float64).view(np.int64)


def _same_cos_sin(values) -> None:
    arr = np.array(values, dtype=np.float64)
    c, s = AM.cos_sin_deg(arr)
    one = [cos_sin_deg(v) for v in arr.tolist()]
    assert (_bits(c) == _bits([p[0] for p in one])).all() and (_bits(s) == _bits([p[1] for p in one])).all()


def _same_atan2(ys, xs) -> None:
    y, x = np.array(ys, dtype=np.float64), np.array(xs, dtype=np.float64)
    got = AM.atan2_deg(y, x)
    one = [atan2_deg(a, b) for a, b in zip(y.tolist(), x.tolist())]
    assert (_bits(got) == _bits(one)).all()


def test_both_forms_agree_on_the_edges():
    _same_cos_sin(EDGES)
    pairs = [(a, b) for a in EDGES for b in EDGES]
    _same_atan2([p[0] for p in pairs], [p[1] for p in pairs])


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=1, max_size=50))
def test_both_forms_of_cos_sin_agree_to_the_bit(values):
    _same_cos_sin(values)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=50))
def test_both_forms_of_atan2_agree_to_the_bit(pairs):
    _same_atan2([p[0] for p in pairs], [p[1] for p in pairs])


def test_atan2_of_the_zeros_and_the_axes():
    assert atan2_deg(0.0, 0.0) == atan2_deg(-0.0, -0.0) == 0.0
    assert (atan2_deg(0.0, 5.0), atan2_deg(5.0, 0.0), atan2_deg(0.0, -5.0), atan2_deg(-5.0, 0.0)) == (
        0.0,
        90.0,
        180.0,
        -90.0,
    )
    assert atan2_deg(3.0, 3.0) == 45.0


def test_exact_cos_sin_needs_a_positive_count():
    with pytest.raises(ValueError):
        exact_cos_sin(1, 0)
