"""One clock for every way a world ticks: lockstep, realtime, and realtime's first-tick barrier.

Pure (time is injected): it says until when a tick's actions are waited for and how long to
sleep before the next tick starts. The world process and the in-process runner both use it.

- **Lockstep**: every tick waits for its actions up to ``agent_timeout`` after its scans went
  out, and the next tick starts at once.
- **Realtime**: tick n starts at ``t0 + n / tick_rate``. Its actions are waited for until
  95% of the period has passed, from the tick's start or from its scans if they went out
  late. The first tick is a barrier, as a lockstep tick: it waits up to ``agent_timeout``,
  and ``t0`` is when its actions are in (the first message each way warms every route).
  After falling more than 10 periods behind, the clock starts again from now instead of
  bursting to catch up; after a pause it resumes without a burst either.
"""

from __future__ import annotations

import time
from typing import Callable

__all__ = [
    "BEHIND_PERIODS",
    "Clock",
    "DEADLINE_FRACTION",
]

#: Realtime: the share of a tick's period the world waits for actions; the rest is for
#: stepping and publishing the events (docs/performance.md says how long that takes).
DEADLINE_FRACTION = 0.95
#: Realtime: this many periods behind, the clock gives up catching up.
BEHIND_PERIODS = 10


class Clock:
    def __init__(
        self,
        tick_rate: float,
        realtime: bool,
        agent_timeout: float = 2.0,
        now: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.period = 1.0 / tick_rate
        self.realtime = realtime
        self.agent_timeout = agent_timeout
        self.now = now
        self.n = 0  # ticks stepped under this clock
        self.t0 = now()  # when tick 0 started (realtime)
        self._pause_at: float | None = None

    @property
    def barrier(self) -> bool:
        """Whether the coming tick waits for every action (lockstep, or realtime's first)."""
        return not self.realtime or self.n == 0

    def deadline(self, published_at: float) -> float:
        """Until when the coming tick's actions are waited for, its scans having gone out at
        ``published_at``."""
        if self.barrier:
            return published_at + self.agent_timeout
        start = self.t0 + self.n * self.period
        return max(start, published_at) + DEADLINE_FRACTION * self.period

    def actions_in(self) -> None:
        """The coming tick's wait is over: realtime's clock starts at the first one."""
        if self.realtime and self.n == 0:
            self.t0 = self.now()

    def stepped(self) -> float:
        """A tick was stepped; returns the seconds to sleep before the next one starts."""
        self.n += 1
        if not self.realtime:
            return 0.0
        delay = self.t0 + self.n * self.period - self.now()
        if delay < -BEHIND_PERIODS * self.period:
            self.t0 = self.now() - self.n * self.period  # far behind: do not burst to catch up
            return 0.0
        return max(0.0, delay)

    def pause(self) -> None:
        """The world stops ticking (a pause command)."""
        if self._pause_at is None:
            self._pause_at = self.now()

    def resume(self) -> None:
        """The world ticks again: the schedule shifts by the pause, with no burst after it and
        no wait for the time it lasted."""
        if self._pause_at is not None:
            self.t0 += self.now() - self._pause_at
            self._pause_at = None
