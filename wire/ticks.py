"""Which of a world's ticks a receiver takes: the rules every process that follows the world's
tick stream shares (an agent's ``sense``, a learner host's learners, the monitor's events): how
far a tick may jump, how a jump is confirmed, when a ``done`` ends this run. Stdlib only (the
lean agent process imports it)."""

from __future__ import annotations

__all__ = [
    "MAX_TICK_JUMP",
    "MAX_TICK_RATE",
    "TickFollower",
    "ends_this_run",
    "take_all",
]

#: A receiver that has seen tick t refuses a tick more than this far ahead (about 10 hours at
#: 125 Hz): no world jumps so far, while a forged or corrupt tick must not capture a learner.
MAX_TICK_JUMP = 125 * 3600 * 10

#: The fastest a world ticks, for bounding a jump by the time it had: lockstep in one process
#: runs about 4,000 ticks per second here, a Zenoh fleet about 1,000.
MAX_TICK_RATE = 20_000


class TickFollower:
    """Which ticks of one world's stream a receiver takes (an agent's ``sense``, a host's
    learners). Ticks go forward one by one, or by up to ``jump`` (an agent in a Wait is not asked
    for ``wait_ticks`` ticks). Another world epoch is taken only after the world process was seen
    to go (its liveliness token ended: ``world_gone``), which no stranger can fake while the world
    runs: a restarted world rewinds to its checkpoint and is taken at once. A jump further ahead
    (the link was cut) is taken only once a second tick just after it, from the same epoch,
    confirms it, and only as far as the world could have ticked since the last tick taken
    (``MAX_TICK_RATE``). Until its first tick has been followed by another, a pair of ticks may
    replace it (a forged first tick). So no forged tick, however well formed, carries a learner
    away from the world's ticks; a real jump costs the one tick that confirms it."""

    __slots__ = ("jump", "last", "epoch", "_pending", "_at", "_sure", "_now", "_rate", "_gone")

    def __init__(self, jump: int, now=None, max_rate: float = MAX_TICK_RATE) -> None:
        import time  # lazy: kept off the lean agent process

        self.jump = max(1, int(jump))
        self.last = -1  # the last tick taken (-1: none yet)
        self.epoch: int | None = None  # the world process's epoch it came with
        self._pending: tuple | None = None
        self._now = now or time.monotonic
        self._rate = max_rate
        self._at = 0.0  # when the last tick was taken
        self._sure = False  # the last tick taken was followed by another
        self._gone = False  # the world process was seen to go since then

    def world_gone(self) -> None:
        """The world's liveliness token ended: the next epoch may be a restarted world."""
        self._gone = True

    def take(self, t: int, epoch: int | None = None) -> bool:
        last, jump = self.last, self.jump
        sure = True
        if last < 0:
            ok, sure = True, False  # the first tick
        elif epoch == self.epoch:
            if last < t <= last + jump:
                ok = True  # the usual case
            elif last - jump <= t <= last:
                return False  # a repeat, or late
            elif t > last:
                ok = self._confirms(t, epoch, t - last)  # far ahead
            else:
                ok = not self._sure and self._confirms(t, epoch, 0)  # far behind a first tick never followed
        elif self._gone or not self._sure:
            ok = t <= last + jump or self._confirms(t, epoch, t - last)  # a restarted world rewinds
        else:
            return False  # another epoch while the world runs
        if ok:
            self.last, self.epoch, self._pending, self._at, self._sure = t, epoch, None, self._now(), sure
            self._gone = False
        return ok

    def _confirms(self, t: int, epoch: int | None, ahead: int) -> bool:
        if ahead > self.jump + self._rate * (self._now() - self._at):
            return False  # further than the world could go
        p = self._pending
        if p is not None and p[0] == epoch and p[1] < t <= p[1] + self.jump:
            return True
        self._pending = (epoch, t)
        return False


def take_all(followers: list, t: int, epoch: int | None = None) -> list[bool]:
    """``f.take(t, epoch)`` for each of ``followers`` in order (None: a receiver that is not
    there, False): the same answers and the same states, the usual case (the next ticks of the
    same epoch, within the jump) taken inline, its clock read once for the followers that share
    it (one message's: they take the tick at the same moment). A learner host's batch of scans
    takes 500 in about two thirds of the time of 500 calls."""
    out = []
    append = out.append
    clock, now = None, 0.0
    for f in followers:
        if f is None:
            append(False)
            continue
        last = f.last
        if last >= 0 and epoch == f.epoch and last < t <= last + f.jump:
            if f._now is not clock:
                clock = f._now
                now = clock()
            f.last, f._at = t, now
            if f._pending is not None or not f._sure or f._gone:  # (the steady state: already so)
                f._pending, f._sure, f._gone = None, True, False
            append(True)
        else:
            append(f.take(t, epoch))
    return out


def ends_this_run(done_tick: int, last: int) -> bool:
    """Whether a ``done`` for ``done_tick`` can end the run of a receiver that has seen tick
    ``last`` (-1: none): not an earlier tick, not an absurdly later one."""
    return last <= done_tick <= max(0, last) + MAX_TICK_JUMP
