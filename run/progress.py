"""Progress on stderr: one line rewritten in place on a terminal, a line every few seconds
otherwise (logs, CI). stdout stays clean for --json."""

from __future__ import annotations

import sys
import time

__all__ = [
    "Progress",
    "format_eta",
]


class Progress:
    def __init__(
        self,
        total_ticks: int | None,
        tick_rate: float,
        enabled: bool = True,
        stream=None,
        every: float | None = None,
    ) -> None:
        self.total = total_ticks
        self.rate = tick_rate
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.enabled = enabled
        self.every = every if every is not None else (0.25 if self.tty else 5.0)
        self.t0 = time.monotonic()
        self._last = 0.0
        self._shown = False
        self._ref: tuple[float, int] | None = None  # (time, tick) of the last line

    def update(self, tick: int, figures: dict, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self.every:
            return
        self._last = now
        # the current speed: since the last line (the start-up time would drag an average down)
        t_ref, tick_ref = self._ref if self._ref is not None else (self.t0, 0)
        rate = (tick - tick_ref) / max(now - t_ref, 1e-9)
        self._ref = (now, tick)
        sim = tick / self.rate
        head = f"{sim:7.1f}s"
        if self.total:
            head += f" / {self.total / self.rate:.0f}s ({100.0 * tick / self.total:3.0f}%)"
        parts = [head, f"{rate:7.0f} ticks/s"]
        if self.total and 0 < tick < self.total and rate > 0:
            parts.append(f"ETA {format_eta((self.total - tick) / rate)}")
        parts += [f"{k} {v}" for k, v in figures.items()]
        line = "  ".join(parts)
        if self.tty:
            self.stream.write("\r\x1b[2K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self.enabled and self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()


def format_eta(seconds: float) -> str:
    """12s, 3m05s, 2h10m."""
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"
