"""The tick gate: which actions a tick takes and what it counts, without Zenoh or processes."""

import threading

import pytest

from fleet.world.gate import TickGate


def gate(members=range(10)):
    members = set(members)
    return TickGate(member=lambda aid: aid in members, now=lambda: 42.0)


def test_all_actions_in_completes_the_tick():
    g = gate()
    g.open(5, deciding=[0, 1, 2], alive={0, 1, 2})
    assert not g.all_in
    g.take(0, 5, 1, -10.0)
    g.take(2, 5, 0, 3.0)
    assert not g.wait(0)
    g.take(1, 5, 3, 10.0)
    assert g.wait(0) and g.all_in_at == 42.0
    actions, decisions, missing = g.close([0, 1, 2], realtime=False)
    assert actions == {0: 1, 1: 3, 2: 0} and decisions[0] == (1, -10.0) and missing == set()
    assert (g.rejected, g.lockstep_timeouts, g.deadline_misses) == (0, 0, 0)


def test_a_tick_with_nobody_to_wait_for_is_in_at_once():
    g = gate()
    g.open(0, deciding=[3], alive=set())  # its token is not up: not waited on
    assert g.wait(0)


def test_a_token_lost_mid_tick_no_longer_holds_it_up():
    g = gate()
    g.open(1, deciding=[0, 1], alive={0, 1})
    g.take(0, 1, 0, 1.0)
    g.drop(1)
    assert g.wait(0)
    actions, _, missing = g.close([0, 1], realtime=False)
    assert actions == {0: 0} and missing == set() and g.lockstep_timeouts == 0


def test_duplicates_future_ticks_and_strangers_are_rejected():
    g = gate(members=[0, 1])
    g.open(3, deciding=[0], alive={0, 1})
    g.take(0, 3, 0, 1.0)
    g.take(0, 3, 1, 1.0)  # a second action for the same tick
    g.take(1, 3, 0, 1.0)  # not asked this tick
    g.take(0, 4, 0, 1.0)  # a future tick
    g.take(7, 2, 0, 1.0)  # not in the world
    assert g.rejected == 4
    assert g.close([0], realtime=False)[0] == {0: 0}


def test_a_late_action_is_applied_next_tick_and_an_old_one_is_stale():
    g = gate()
    g.open(10, deciding=[0, 1], alive={0, 1})
    g.take(0, 10, 2, 0.0)
    actions, _, missing = g.close([0, 1], realtime=True)
    assert missing == {1} and g.deadline_misses == 1 and g.misses[1] == 1
    g.open(11, deciding=[0, 1], alive={0, 1})
    g.take(1, 10, 1, 5.0)  # tick 10's, one tick late: a late arrival
    assert g.late_arrivals == 1
    g.take(1, 10, 1, 5.0)  # the same again: a repeat
    assert g.rejected == 1
    g.take(0, 11, 0, 0.0)
    actions, _, missing = g.close([0, 1], realtime=True)
    assert actions == {0: 0, 1: 1} and missing == {1}  # the late action stands in for tick 11's
    g.open(14, deciding=[0], alive={0, 1})
    g.take(1, 11, 2, 0.0)  # 3 ticks late: stale, not applied
    assert g.stale == 1
    assert g.close([0, 1], realtime=True)[0] == {}


def test_a_fresher_action_beats_a_late_one():
    g = gate()
    g.open(1, deciding=[0], alive={0})
    g.close([0], realtime=True)
    g.open(2, deciding=[0], alive={0})
    g.take(0, 1, 1, 0.0)  # late, for tick 1
    g.take(0, 2, 2, 0.0)  # fresh, for tick 2
    assert g.close([0], realtime=True)[0] == {0: 2}


def test_lockstep_waits_for_a_silent_agent_once_until_it_answers():
    g = gate()
    g.open(0, deciding=[0, 1], alive={0, 1})
    g.take(0, 0, 0, 0.0)
    _, _, missing = g.close([0, 1], realtime=False)
    assert missing == {1} and g.lockstep_timeouts == 1 and g.unresponsive == {1}
    g.open(1, deciding=[0, 1], alive={0, 1})
    assert g.expect == {0}  # not waited on again...
    g.take(1, 0, 2, 0.0)  # ...until it answers (a late answer counts)
    assert g.unresponsive == set()
    g.take(0, 1, 0, 0.0)
    g.close([0, 1], realtime=False)
    g.open(2, deciding=[0, 1], alive={0, 1})
    assert g.expect == {0, 1}


def test_a_host_answers_only_for_its_own_agents():
    g = gate()
    g.open(4, deciding=[0, 1, 2, 3], alive={0, 1, 2, 3})
    g.take_many([0, 1], 4, [1, 2], [1.0, 2.0], carried={0, 1})  # the fast path
    g.take_many([2, 3], 4, [0, 0], [0.0, 0.0], carried={2})  # 3 is not this host's
    assert g.rejected == 1 and set(g.acts) == {0, 1, 2}
    g.take_many([3], 4, [3], [0.0], carried={3})
    assert g.wait(0)


def test_actions_from_many_threads_are_all_taken_once():
    g = gate(members=range(200))
    ids = list(range(200))
    g.open(0, deciding=ids, alive=set(ids))
    threads = [
        threading.Thread(target=lambda k=k: [g.take(a, 0, 0, 0.0) for a in ids[k::4]]) for k in range(4)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert g.wait(1.0) and len(g.close(ids, realtime=False)[0]) == 200 and g.rejected == 0


@pytest.mark.parametrize("realtime", [True, False])
def test_a_missing_action_is_counted_by_the_clock_s_kind(realtime):
    g = gate()
    g.open(0, deciding=[0], alive={0})
    g.close([0], realtime=realtime)
    assert (g.deadline_misses, g.lockstep_timeouts) == ((1, 0) if realtime else (0, 1))
