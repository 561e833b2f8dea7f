"""The statistics every report uses, over repeats (seeds): the mean, sample standard deviation
and 95% t interval (``summarize``), paired comparisons seed by seed (``paired``), the bootstrap
of the seeds (``bootstrap``, ``BOOTSTRAP`` resamples unless told; ``percentile_bounds``), and
how a summary reads in a report. Pure (the standard library only): the monitor's and the lab's.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

__all__ = [
    "BOOTSTRAP",
    "bootstrap",
    "bounds_text",
    "change_text",
    "ci_text",
    "interval_text",
    "mean_std_text",
    "number_text",
    "paired",
    "percentile_bounds",
    "ratio_text",
    "stat_text",
    "summarize",
    "t95",
]

T = TypeVar("T")

#: The bootstrap's resamples, in every report that resamples the seeds (a parameter of
#: ``bootstrap`` changes it for one call).
BOOTSTRAP = 2000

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
    """The two-sided 95% Student t critical value for ``df`` degrees of freedom (nan for none;
    1.96 past 120)."""
    if df <= 0:
        return math.nan
    if df > 120:
        return 1.96
    # between tabulated values take the largest tabulated df at or below: a slightly wider,
    # conservative interval
    return _T95[max(k for k in _T95 if k <= df)]


def summarize(values: Sequence[float]) -> dict:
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


def paired(a: Mapping[Any, T], b: Mapping[Any, T], value: Callable[[T, T], float | None]) -> dict:
    """A paired comparison: ``value(a[k], b[k])`` for every key (seed) both have, in key order,
    summarised (``summarize``); a value of None (no comparison on that seed: a zero to divide
    by, say) is left out."""
    vals = [value(a[k], b[k]) for k in sorted(a.keys() & b.keys())]
    return summarize([v for v in vals if v is not None])


def bootstrap(
    n: int, statistic: Callable[[list[int]], T], resamples: int = BOOTSTRAP, seed: int = 0
) -> list[T]:
    """``statistic(pick)`` for each of ``resamples`` resamples with replacement of ``n`` items:
    ``pick`` is the resample's ``n`` indices into them (0..n-1). The resamples come from one
    fixed stream (``random.Random(seed)``): the same figures twice. A statistic that takes the
    same indices of several lists keeps them paired (seed k of each)."""
    if n < 1 or resamples < 1:
        return []
    rng = random.Random(seed)
    return [statistic([rng.randrange(n) for _ in range(n)]) for _ in range(resamples)]


def percentile_bounds(values: Sequence[T], tail: float = 0.025) -> tuple[T, T]:
    """The values at the ``tail`` and ``1 - tail`` quantiles (a 95% percentile interval of a
    bootstrap's figures by default): the sorted values' entries at ``int(tail * n)`` and
    ``int((1 - tail) * n)`` (the last at most)."""
    if not values:
        raise ValueError("percentile_bounds of no values")
    s = sorted(values)
    return s[int(tail * len(s))], s[min(len(s) - 1, int((1.0 - tail) * len(s)))]


# ------------------------------------------------------------------- how a summary reads


def number_text(v: float, digits: int = 3, whole_from: float = 100.0) -> str:
    """A figure for a report: whole with thousands separators from ``whole_from`` on, else
    ``digits`` significant digits."""
    return f"{v:,.0f}" if abs(v) >= whole_from else f"{v:.{digits}g}"


def interval_text(s: dict, digits: int = 3, whole_from: float = 100.0) -> str:
    """``summarize``'s result as "mean [lo, hi]" in significant digits (``number_text``): the
    mean alone for one value, "-" for none."""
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


def stat_text(st: dict | None, text: Callable[[dict], str]) -> str:
    """``text(st)`` of a summary, or "n/a" where it has none (no runs, no interval)."""
    if not st or st.get("mean") is None or st.get("lo", 0) is None:
        return "n/a"
    return text(st)


def ci_text(st: dict | None, digits: int = 3) -> str:
    """A mean with its interval in ``digits`` decimals: '0.093 [0.089, 0.097]' ("n/a": none)."""
    return stat_text(st, lambda s: f"{s['mean']:.{digits}f} {bounds_text(s, digits)}")


def bounds_text(st: dict | None, digits: int = 1) -> str:
    """An interval alone in ``digits`` decimals: '[11.1, 13.5]' ("n/a": none)."""
    return stat_text(st, lambda s: f"[{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]")


def mean_std_text(st: dict | None, digits: int = 1) -> str:
    """A mean and its standard deviation in ``digits`` decimals: '12.3 ± 1.2' ("n/a": none)."""
    return stat_text(st, lambda s: f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}")


def change_text(st: dict | None) -> str:
    """A paired change in percent with its interval: '-27% [-31%, -23%]' ("n/a": none)."""
    return stat_text(st, lambda s: f"{s['mean']:+.0f}% [{s['lo']:+.0f}%, {s['hi']:+.0f}%]")


def ratio_text(st: dict | None, digits: int = 2) -> str:
    """A paired ratio with its interval: '0.73x [0.70, 0.76]' ("n/a": none)."""
    return stat_text(st, lambda s: f"{s['mean']:.{digits}f}x [{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]")
