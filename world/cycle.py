"""The tick cycle every world runs, whatever carries its learners: ``sense -> learners -> step``.

One loop for both transports. The in-process runner's learners are objects in the same
process; the world process's learners are other processes behind Zenoh. Each supplies a
``Driver`` (below); the loop, the pacing (``Clock``), the checkpoint cadence and realtime's
pipelining are the same code for both, so "the same run on both transports" is built in.

A tick::

    driver.between_ticks()                    # membership and commands change the World here
    sensing = world.sense()
    published_at = driver.deliver(sensing)    # the learners get their scans
    actions, decisions = driver.collect(sensing, clock.deadline(published_at))
    events = world.step(actions)
    checkpoint() every checkpoint_every ticks of the World
    [realtime: driver.stepped(events, decisions) here, before the next tick's scans]
    [pipelined: the next tick is sensed and delivered here, before the events]
    driver.stepped(events, decisions)         # events, metrics, snapshots (lockstep)
    sleep until the next tick (realtime)

While ``driver.paused()``, no tick is stepped: ``driver.idle()`` runs once per period instead.

Pipelining (realtime clocks, and drivers whose ``pipeline`` is true: the world process's, whose
learners are elsewhere) senses and delivers tick k+1 right after tick k is stepped, before the
world sleeps until tick k+1 starts. In lockstep tick k's events go out after those scans, so
the learners compute while the world publishes its events and snapshots; in realtime they go
out before them, so that the monitor's work on them and the world's on its snapshots are done
by the time the learners' answers come in, rather than competing with the learners for the
deadline on a machine with fewer cores than busy processes (docs/performance.md, "Realtime at
2,000 agents"). Neither order changes a tick: the events of tick k are those of tick k, and
the world moves only in ``world.step``.
"""

from __future__ import annotations

import threading
from typing import Callable, Protocol

from fleet.world.clock import Clock

__all__ = [
    "Driver",
    "run_ticks",
]


class Driver(Protocol):
    """What carries a world's learners: in this process, or over the wire."""

    def between_ticks(self) -> None: ...
    def paused(self) -> bool: ...
    def idle(self, period: float) -> None: ...
    def deliver(self, sensing) -> float: ...
    def collect(self, sensing, deadline: float) -> tuple[dict[int, int], dict]: ...
    def stepped(self, events, decisions: dict) -> None: ...


def run_ticks(
    world,
    clock: Clock,
    driver: Driver,
    stop: threading.Event,
    total: int | None = None,
    checkpoint_every: int | None = None,
    checkpoint: Callable[[], None] | None = None,
) -> int:
    """Tick ``world`` until it reaches ``total`` ticks (None: until ``stop``); returns the
    ticks stepped. Realtime clocks and drivers with ``pipeline`` set pipeline: tick k+1 is
    sensed and delivered right after tick k is stepped, so the learners work while the world
    publishes tick k's events (lockstep) or while it would sleep (realtime, where tick k's
    events go out first: the module's docstring)."""
    pipelined = clock.realtime or bool(getattr(driver, "pipeline", False))
    events_first = clock.realtime  # (tick k's events before tick k+1's scans: the module's docstring)
    stepped = 0

    def more() -> bool:
        return not stop.is_set() and (total is None or world.tick < total)

    ahead = None
    while more():
        if ahead is None:
            driver.between_ticks()
            if driver.paused():
                clock.pause()
                driver.idle(clock.period)
                continue
            clock.resume()
            sensing = world.sense()
            ahead = sensing, driver.deliver(sensing)
        sensing, published_at = ahead
        ahead = None
        actions, decisions = driver.collect(sensing, clock.deadline(published_at))
        clock.actions_in()
        events = world.step(actions)
        stepped += 1
        if checkpoint is not None and checkpoint_every and world.tick % checkpoint_every == 0:
            checkpoint()
        if events_first:
            driver.stepped(events, decisions)
        if pipelined and more():
            driver.between_ticks()
            if not driver.paused():
                sensing = world.sense()
                ahead = sensing, driver.deliver(sensing)
        if not events_first:
            driver.stepped(events, decisions)
        delay = clock.stepped()
        if delay > 0:
            stop.wait(delay)
    return stepped
