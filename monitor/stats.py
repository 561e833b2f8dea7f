"""Summary statistics over repeats: mean, sample standard deviation, 95% t interval. Pure."""

from __future__ import annotations

import math

# two-sided 95% Student t critical values, by degrees of freedom
_T95 = {
    1: 12.706,
    2: 4.303,
    3: 3.182,
    4: 2.776,
    5: 2.571,
    6: 2.447,
    7: 2.365,
    8: 2.306,
    9: 2.262,
    10: 2.228,
    11: 2.201,
    12: 2.179,
    13: 2.160,
    14: 2.145,
    15: 2.131,
    16: 2.120,
    17: 2.110,
    18: 2.101,
    19: 2.093,
    20: 2.086,
    25: 2.060,
    30: 2.042,
    40: 2.021,
    60: 2.000,
    120: 1.980,
}


def t95(df: int) -> float:
    if df <= 0:
        return math.nan
    if df > 120:
        return 1.96
    # between tabulated values take the largest tabulated df at or below: a slightly wider,
    # conservative interval
    return _T95[max(k for k in _T95 if k <= df)]


def summarize(values: list[float]) -> dict:
    """n, mean, std (ddof=1), and the 95% confidence interval of the mean (lo, hi). Where no
    value is negative (counts, distances, rates), the interval is floored at 0: the t interval
    of a few skewed counts can reach below 0 (2,950 [-360, 6,259] over 2 seeds), which no mean
    of them can."""
    n = len(values)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "lo": None, "hi": None}
    mean = sum(values) / n
    if n == 1:
        return {"n": 1, "mean": mean, "std": 0.0, "lo": mean, "hi": mean}
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    std = math.sqrt(var)
    half = t95(n - 1) * std / math.sqrt(n)
    lo = mean - half
    if lo < 0.0 and min(values) >= 0:
        lo = 0.0
    return {"n": n, "mean": mean, "std": std, "lo": lo, "hi": mean + half}


def number_text(v: float, digits: int = 3, whole_from: float = 100.0) -> str:
    """A figure for a report: whole with thousands separators from ``whole_from`` on, else
    ``digits`` significant digits."""
    return f"{v:,.0f}" if abs(v) >= whole_from else f"{v:.{digits}g}"


def interval_text(s: dict, digits: int = 3, whole_from: float = 100.0) -> str:
    """``summarize``'s result as "mean [lo, hi]" (the mean alone for one value, "-" for none)."""
    if not s or s.get("mean") is None:
        return "-"
    if s["n"] < 2:
        return number_text(s["mean"], digits, whole_from)
    return " ".join(
        (
            number_text(s["mean"], digits, whole_from),
            f"[{number_text(s['lo'], digits, whole_from)}, {number_text(s['hi'], digits, whole_from)}]",
        )
    )
