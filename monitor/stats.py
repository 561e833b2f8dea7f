"""Summary statistics over repeats: mean, sample standard deviation, 95% t interval. Pure."""

from __future__ import annotations

import math

# two-sided 95% Student t critical values, by degrees of freedom
_T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262,
        10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110,
        18: 2.101, 19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042, 40: 2.021, 60: 2.000, 120: 1.980}


def t95(df: int) -> float:
    if df <= 0:
        return math.nan
    if df > 120:
        return 1.96
    # between tabulated values take the largest tabulated df at or below: a slightly wider,
    # conservative interval
    return _T95[max(k for k in _T95 if k <= df)]


def summarize(values: list[float]) -> dict:
    """n, mean, std (ddof=1), and the 95% confidence interval of the mean (lo, hi)."""
    n = len(values)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "lo": None, "hi": None}
    mean = sum(values) / n
    if n == 1:
        return {"n": 1, "mean": mean, "std": 0.0, "lo": mean, "hi": mean}
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    std = math.sqrt(var)
    half = t95(n - 1) * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "lo": mean - half, "hi": mean + half}
