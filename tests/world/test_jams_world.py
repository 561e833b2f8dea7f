"""Contacts, stuck carts and deadlocks in the world (issue 47, item 5): two carts head-on in a
corridor one cart wide under contact block, and what reaches the monitor's figures."""

import numpy as np
import pytest

from fleet.monitor.ingest import Ingest
from fleet.monitor.metrics import Metrics
from fleet.monitor.summary import JAM_KEYS
from fleet.wire.actions import KEEP_GOING
from fleet.wire.drawable import check_snapshot
from fleet.wire.messages import decode
from fleet.wire.world_config import WorldConfig
from fleet.world.outbox import events_message
from fleet.world.sim import World
from fleet.world.state import NEWER_ARRAYS

#: A corridor along y = 100, its walls' capsules (radius 5) 11 px above and below: a cart
#: (radius 5) fits with 1 px to spare, two side by side do not.
CORRIDOR = ((40.0, 89.0, 360.0, 89.0), (40.0, 111.0, 360.0, 111.0))


def corridor(contact: str = "block", stuck_s: float = 1.0) -> World:
    cfg = WorldConfig(
        width=400,
        height=200,
        n_obstacles=0,
        n_agents=2,
        walls=CORRIDOR,
        contact=contact,
        stuck_s=stuck_s,
    )
    w = World(cfg)
    w.pos[:] = w.start_pos[:] = [[150.0, 100.0], [190.0, 100.0]]  # 40 px apart, centre to centre
    w.turns[:] = w.start_turns[:] = [0, w.directions // 2]  # facing each other
    return w


def drive(w: World, ticks: int) -> list:
    out = []
    for _ in range(ticks):
        s = w.sense()
        out.append(w.step({aid: KEEP_GOING for aid in s.ids}))
    return out


def test_two_carts_head_on_in_a_corridor_are_one_deadlock_and_neither_passes():
    w = corridor()
    limit = w.jams.limit
    assert limit == 125  # 1 s at 125 Hz
    evs = drive(w, 400)
    first = next(k for k, ev in enumerate(evs) if ev.blocked)
    assert first == 15  # 15 steps each close the 30 px between their discs; then both are blocked
    assert all(sorted(ev.blocked) == [0, 1] and not ev.moved for ev in evs[first:])
    assert w.pos[0, 0] < w.pos[1, 0]  # neither passed
    assert sum(ev.deadlocks for ev in evs) == 1
    qualified = next(k for k, ev in enumerate(evs) if ev.deadlocks)
    assert qualified == first + limit  # blocked for more than stuck_s: not before
    assert all(sorted(ev.deadlocked) == [0, 1] for ev in evs[qualified:])
    assert not any(ev.stuck for ev in evs)  # no scenario: no task, never stuck


def test_under_pass_the_same_carts_go_through_one_another_with_no_contact():
    evs = drive(corridor("pass"), 400)
    assert not any(ev.blocked or ev.deadlocks or ev.deadlocked for ev in evs)


def test_the_figures_reach_the_monitor_the_same_by_events_and_in_process():
    # the Zenoh path (events message -> Ingest -> Metrics) and the in-process one (TickEvents
    # straight into Metrics, as fleet.run.inproc does) count the same
    w = corridor()
    by_wire, here = Metrics(125.0), Metrics(125.0)
    ingest = Ingest(by_wire)
    for ev in drive(w, 300):
        data = events_message(ev, {}, epoch=1)
        assert ingest.event(data)
        m = decode("events", data)
        assert m.get("blk", []) == ev.blocked and m.get("dlk", []) == ev.deadlocked
        here.record_events(ev)  # (fleet.run.inproc's path)
    t = here.totals()
    assert by_wire.totals() == t and by_wire.per_agent() == here.per_agent()
    assert t["deadlocks"] == 1 and t["contacts"] == 2 * (300 - 15)
    assert t["deadlocked_seconds"] == pytest.approx(2 * (300 - 15 - 125) / 125.0)
    assert {k for k in JAM_KEYS} <= set(t)
    st = ingest.status("r", {"world": {"n_obstacles": 0}, "learner": {"approach": "x"}, "clock": "lockstep"})
    assert st["deadlocks"] == 1 and st["contacts"] == t["contacts"]


def test_the_counters_are_no_part_of_the_digest_and_a_checkpoint_keeps_them():
    w = corridor()
    drive(w, 200)
    assert w.jammed.tolist() == [185, 185]
    digest = w.digest_bytes()
    keep = w.jammed.copy()
    w.jammed[:] = 0
    assert w.digest_bytes() == digest
    w.jammed[:] = keep
    back = World.from_state(w.config, w.to_state())
    assert back.jammed.tolist() == [185, 185] and back.digest_bytes() == digest
    # a checkpoint of an earlier release (no counters): they start at 0
    old = {k: v for k, v in w.to_state().items() if k not in NEWER_ARRAYS}
    again = World.from_state(w.config, old)
    assert again.jammed.tolist() == [0, 0] and again.digest_bytes() == digest


def test_a_cart_removed_takes_its_counters_with_it():
    w = corridor()
    drive(w, 50)
    w.add_agent(7)
    assert w.jammed.tolist() == [35, 35, 0]
    w.remove_agent(0)
    assert w.ids == [1, 7] and w.jammed.tolist() == [35, 0]
    ev = drive(w, 1)[0]
    assert not ev.deadlocked and w.jammed[0] == 0  # its partner gone: no jam


def test_a_snapshot_marks_the_deadlocked_carts():
    w = corridor()
    drive(w, 100)
    assert "jam" not in w.snapshot()["agents"]  # (left out while no cart is stuck or deadlocked)
    drive(w, 100)
    snap = w.snapshot()
    assert snap["agents"]["jam"] == [2, 2]
    check_snapshot(snap)  # what a page may draw
    for bad in ([2], [3, 0], [True, 0]):
        with pytest.raises(ValueError):
            check_snapshot({**snap, "agents": {**snap["agents"], "jam": bad}})


def test_a_stuck_cart_with_a_task():
    from fleet.wire.scenario import load_scenario, shipped_path

    sc = load_scenario(shipped_path("hall"))
    cfg = WorldConfig(**sc.world_fields(), n_agents=6, seed=1, stuck_s=0.5)
    assert cfg.contact == "block"  # (a scenario's default)
    w = World(cfg)
    assert w.cargo is not None
    stuck = 0
    for _ in range(2000):  # every cart waits: those given a bag (the first near tick 1,300) stand
        s = w.sense()
        w.cargo.answer_here(s.tick, s.ids, s.poses, s.tasks)  # (idle carts answer the calls)
        ev = w.step({aid: 3 for aid in s.ids})
        stuck += len(ev.stuck)
        tasks = dict(zip(w.ids, w.cargo.tasks(w.ids)))
        assert all(tasks[a] for a in ev.stuck)  # only carts with a task are stuck
    assert stuck > 0 and np.all(w.still >= 0)
