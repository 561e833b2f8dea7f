"""The clock (lockstep, realtime, the first-tick barrier, pause) and the tick cycle, with a fake time."""

import threading

import pytest

from fleet.wire.world_config import WorldConfig
from fleet.world.clock import DEADLINE_FRACTION, Clock
from fleet.world.cycle import run_ticks
from fleet.world.sim import World


class FakeTime:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_lockstep_waits_agent_timeout_and_never_sleeps():
    now = FakeTime()
    c = Clock(125.0, realtime=False, agent_timeout=2.0, now=now)
    for _ in range(3):
        assert c.barrier and c.deadline(now.t) == now.t + 2.0
        c.actions_in()
        assert c.stepped() == 0.0
        now.t += 5.0


def test_realtime_first_tick_is_a_barrier_then_ticks_run_on_the_period():
    now = FakeTime()
    c = Clock(100.0, realtime=True, agent_timeout=2.0, now=now)
    assert c.barrier and c.deadline(now.t) == pytest.approx(102.0)
    now.t = 101.0  # the first actions came in after 1 s
    c.actions_in()
    assert c.t0 == 101.0  # the clock starts there
    assert c.stepped() == pytest.approx(0.01)  # tick 1 starts one period later
    assert not c.barrier
    now.t = 101.01
    assert c.deadline(published_at=101.01) == pytest.approx(101.01 + DEADLINE_FRACTION * 0.01)
    # scans that went out late push the deadline with them
    assert c.deadline(published_at=101.015) == pytest.approx(101.015 + DEADLINE_FRACTION * 0.01)


def test_realtime_far_behind_starts_again_instead_of_bursting():
    now = FakeTime()
    c = Clock(100.0, realtime=True, now=now)
    c.actions_in()
    now.t += 1.0  # a 1 s stall: 100 periods behind
    assert c.stepped() == 0.0
    assert c.t0 + c.n * c.period == pytest.approx(now.t)
    assert c.stepped() == pytest.approx(0.01)  # and on the period again


def test_a_pause_costs_its_length_once():
    # issue 13, item 8: after pause, 10 s, resume, the world must tick at once, not 10 s later
    now = FakeTime()
    c = Clock(125.0, realtime=True, now=now)
    c.actions_in()
    for _ in range(3):
        now.t += c.stepped()  # sleep until the next tick starts
    c.pause()
    now.t += 10.0
    c.pause()  # (called once per idle period: the first one counts)
    c.resume()
    assert c.t0 + c.n * c.period == pytest.approx(now.t)  # the next tick starts now
    assert c.deadline(now.t) == pytest.approx(now.t + DEADLINE_FRACTION * c.period)
    assert c.stepped() == pytest.approx(c.period)


class Recorder:
    """A driver that answers KeepGoing for everyone and records what the cycle did."""

    def __init__(self, pause_at=None, pause_for=0):
        self.calls = []
        self.pause_at, self.pause_for = pause_at, pause_for
        self.idles = 0

    def between_ticks(self):
        self.calls.append("between")

    def paused(self):
        if (
            self.pause_at is not None
            and len([c for c in self.calls if c == "stepped"]) == self.pause_at
            and self.idles < self.pause_for
        ):
            return True
        return False

    def idle(self, period):
        self.idles += 1
        self.calls.append("idle")

    def deliver(self, sensing):
        self.calls.append(("deliver", sensing.tick))
        return 0.0

    def collect(self, sensing, deadline):
        self.calls.append(("collect", sensing.tick))
        return {aid: 0 for aid in sensing.ids}, {}

    def stepped(self, ev, decisions):
        self.calls.append("stepped")


def test_the_cycle_runs_to_the_total_with_checkpoints_on_the_world_s_ticks():
    w = World(WorldConfig(n_agents=2, n_obstacles=5, seed=1))
    saved = []
    d = Recorder()
    n = run_ticks(
        w,
        Clock(125.0, realtime=False),
        d,
        threading.Event(),
        total=10,
        checkpoint_every=4,
        checkpoint=lambda: saved.append(w.tick),
    )
    assert n == 10 and w.tick == 10 and saved == [4, 8]
    assert d.calls[:4] == ["between", ("deliver", 0), ("collect", 0), "stepped"]


def test_realtime_pipelines_the_next_tick_after_the_events():
    w = World(WorldConfig(n_agents=1, n_obstacles=0, seed=1, tick_rate=1000.0))
    d = Recorder()
    run_ticks(w, Clock(1000.0, realtime=True), d, threading.Event(), total=3)
    # tick 0's events go out (stepped), then tick 1 is delivered at once, before the world sleeps
    # until tick 1 starts; the last tick delivers nothing after
    assert d.calls == [
        "between",
        ("deliver", 0),
        ("collect", 0),
        "stepped",
        "between",
        ("deliver", 1),
        ("collect", 1),
        "stepped",
        "between",
        ("deliver", 2),
        ("collect", 2),
        "stepped",
    ]


def test_a_paused_cycle_idles_and_steps_no_tick():
    w = World(WorldConfig(n_agents=1, n_obstacles=0, seed=1))
    d = Recorder(pause_at=2, pause_for=3)
    run_ticks(w, Clock(125.0, realtime=False), d, threading.Event(), total=4)
    assert d.idles == 3 and w.tick == 4


def test_a_stop_ends_the_cycle_at_the_next_tick():
    w = World(WorldConfig(n_agents=1, n_obstacles=0, seed=1))
    stop = threading.Event()

    class Stopper(Recorder):
        def stepped(self, ev, decisions):
            super().stepped(ev, decisions)
            if ev.tick == 4:
                stop.set()

    assert run_ticks(w, Clock(125.0, realtime=False), Stopper(), stop) == 5


def test_a_driver_that_pipelines_does_so_in_lockstep_and_the_world_is_the_same():
    class Piped(Recorder):
        pipeline = True

    a, b = (World(WorldConfig(n_agents=3, n_obstacles=20, seed=2)) for _ in range(2))
    d = Piped()
    run_ticks(a, Clock(125.0, realtime=False), d, threading.Event(), total=3)
    assert d.calls == [
        "between",
        ("deliver", 0),
        ("collect", 0),
        "between",
        ("deliver", 1),
        "stepped",
        ("collect", 1),
        "between",
        ("deliver", 2),
        "stepped",
        ("collect", 2),
        "stepped",
    ]
    run_ticks(b, Clock(125.0, realtime=False), Recorder(), threading.Event(), total=3)
    assert a.digest_bytes() == b.digest_bytes()
