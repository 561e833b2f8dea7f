"""The report's number formats (lab/report.py, lab/report_area.py): a statistic as text, or
n/a where it has none."""

from __future__ import annotations


def _stat(st: dict | None, text) -> str:
    """``text(st)`` of a statistic, or n/a where it has none (no runs, no interval)."""
    if not st or st.get("mean") is None or st.get("lo", 0) is None:
        return "n/a"
    return text(st)


def _fmt(st: dict | None, digits: int = 1) -> str:
    """A mean and its standard deviation: '12.3 ± 1.2'."""
    return _stat(st, lambda s: f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}")


def _ci(st: dict | None, digits: int = 1) -> str:
    """A 95% interval: '[11.1, 13.5]'."""
    return _stat(st, lambda s: f"[{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]")


def _verdict(ok: bool, yes: str, no: str) -> str:
    return f"**Matches**: {yes}" if ok else f"**Differs**: {no}"


def _pct(st: dict | None) -> str:
    """A paired change in percent with its interval: '-27% [-31%, -23%]'."""
    return _stat(st, lambda s: f"{s['mean']:+.0f}% [{s['lo']:+.0f}%, {s['hi']:+.0f}%]")


def _x(st: dict | None, digits: int = 2) -> str:
    """A paired ratio with its interval: '0.73x [0.70, 0.76]'."""
    return _stat(st, lambda s: f"{s['mean']:.{digits}f}x [{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]")


def _m(st: dict | None, digits: int = 3) -> str:
    """A mean with its interval: '0.093 [0.089, 0.097]'."""
    return _stat(st, lambda s: f"{s['mean']:.{digits}f} {_ci(s, digits)}")


def _signed(v: float | None) -> str:
    return "n/a" if v is None else f"{v:+.0f}%"
