"""The experiment report's words around its figures (lab/report.py, lab/report_area.py): a
verdict against the paper, a signed percent. The figures' own formats (a summary with its
interval, a paired change or ratio) are the statistics module's (fleet.monitor.stats)."""

from __future__ import annotations

__all__ = ["signed_percent", "verdict"]


def verdict(ok: bool, yes: str, no: str) -> str:
    """'**Matches**: ``yes``' where ``ok``, else '**Differs**: ``no``'."""
    return f"**Matches**: {yes}" if ok else f"**Differs**: {no}"


def signed_percent(v: float | None) -> str:
    """A percent with its sign, whole: '+228%' (n/a for None)."""
    return "n/a" if v is None else f"{v:+.0f}%"
