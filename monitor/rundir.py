"""The run directory: config.json, series.csv, agents.csv, summary.json, qtables/.

Every file is written whole through a temporary file and a rename, or appended to line by
line (series.csv), so a reader never sees a torn JSON file.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from fleet.monitor.metrics import SERIES_HEADER, Metrics
from fleet.runtime import atomic_write, json_text

__all__ = [
    "RunDir",
]


class RunDir:
    """Writes one run's files under ``root``."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.qtables = self.root / "qtables"
        self._series = None

    def qtable_path(self, agent_id: int) -> Path:
        return self.qtables / f"agent-{agent_id}.qtable"

    def write_json(self, name: str, obj: object, indent: int | None = 2) -> Path:
        """``obj`` as ``name`` (atomically), indented for people unless ``indent`` is None
        (json's C encoder, for the monitor's state twice a second: docs/performance.md)."""
        path = self.root / name
        atomic_write(path, (json_text(obj, indent=indent) + "\n").encode())
        return path

    def append_series(self, rows: list[list]) -> None:
        """Append complete time-series rows to series.csv (header on first use)."""
        if self._series is None:
            path = self.root / "series.csv"
            new = not path.exists() or path.stat().st_size == 0
            self._series = open(path, "a", newline="", encoding="utf-8")
            if new:
                csv.writer(self._series).writerow(SERIES_HEADER)
        if rows:
            buf = io.StringIO()
            csv.writer(buf).writerows(rows)
            self._series.write(buf.getvalue())
            self._series.flush()

    def resume_series(self, rows: int) -> None:
        """Keep the header and the first ``rows`` complete rows of series.csv, dropping a torn
        last line or rows written after the state a restarted monitor resumes from."""
        path = self.root / "series.csv"
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True) if path.exists() else []
        complete = [ln for ln in lines if ln.endswith("\n")]
        keep = complete[: 1 + rows] if complete else []
        if len(keep) < 1 + rows:
            raise ValueError(f"series.csv has {max(0, len(complete) - 1)} rows, the monitor's state {rows}")
        atomic_write(path, "".join(keep).encode())

    def write_agents(self, metrics: Metrics) -> None:
        per = metrics.per_agent()
        cols = [
            "agent",
            "collisions",
            "collision_events",
            "leaves",
            "distance",
            "collisions_per_distance",
            "decisions",
            "mean_reward",
            "negative_rewards",
            "contacts",
            "stuck_seconds",
            "deadlocked_seconds",
        ]
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(cols)
        for aid, fig in per.items():
            w.writerow([aid, *(fig[c] for c in cols[1:])])
        atomic_write(self.root / "agents.csv", buf.getvalue().encode())

    def close(self) -> None:
        if self._series is not None:
            self._series.close()
            self._series = None
