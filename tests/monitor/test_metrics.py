"""Aggregation: totals, per-agent figures, and the per-second series."""

import json

import pytest

from fleet.monitor.metrics import SERIES_HEADER, TALLY_CACHE_MIN, Metrics
from fleet.monitor.summary import run_digest


def feed(m: Metrics, tick, decided=(0, 1), collided=(), entered=(), left=(), moved=(0, 1), step=1.0):
    m.record_tick(tick, decided, collided, entered, left, moved, step)


def test_totals_and_per_agent():
    m = Metrics(tick_rate=10)
    feed(m, 0, collided=(0,), entered=(0,))
    feed(m, 1, collided=(0, 1), entered=(1,), left=(1,))
    feed(m, 2, moved=(0,))
    m.record_reward(0, 0, -10.0)
    m.record_reward(1, 0, 30.0)
    t = m.totals()
    assert (t["collisions"], t["collision_events"], t["leaves"], t["decisions"]) == (3, 2, 1, 6)
    assert t["distance"] == 5.0 and t["collisions_per_distance"] == pytest.approx(0.6)
    assert t["mean_reward"] == 10.0
    a = m.per_agent()
    assert a["0"]["collisions"] == 2 and a["1"]["leaves"] == 1 and a["1"]["distance"] == 2.0
    assert a["0"]["mean_reward"] == -10.0


def test_the_paper_s_own_count_and_collisions_per_agent_second():
    # section 4: "a collision was counted every time an agent received a negative reward";
    # and a waiting agent adds time (agent-seconds) but no distance
    m = Metrics(tick_rate=10)
    for tick in range(20):
        m.record_tick(tick, [0], [0] if tick < 4 else [], [], [], [], 1.0, present=2)
    m.record_rewards(0, [0, 1], [-10.0, 10.0])
    m.record_rewards(1, [0, 1], [-10.0, None])
    m.record_reward(1, 2, -3.0)
    t = m.totals()
    assert t["negative_rewards"] == 3 and m.per_agent()["1"]["negative_rewards"] == 1
    assert t["agent_seconds"] == 4.0  # 2 agents x 20 ticks at 10 Hz
    assert t["collisions_per_agent_second"] == 1.0  # 4 collisions in 4 agent-seconds
    assert t["distance"] == 0.0 and t["collisions_per_distance"] == 0.0  # nobody moved
    assert "agent_seconds" not in m.per_agent()["0"]
    rows = m.rows(final=True)
    head = dict(zip(SERIES_HEADER, rows[0]))
    assert head["negative_rewards"] == 3 and head["agent_ticks"] == 20


def test_collisions_split_into_obstacle_and_agent_caused():
    m = Metrics(tick_rate=10)
    m.record_tick(0, [0, 1, 2], [0, 1, 2], [0, 1, 2], [], [0, 1, 2], 1.0, present=3, by_obstacle=[1])
    m.record_tick(1, [0, 1, 2], [1, 2], [], [], [0, 1, 2], 1.0, present=3, by_obstacle=[1, 2])
    t = m.totals()
    assert (t["collisions"], t["obstacle_collisions"], t["agent_collisions"]) == (5, 3, 2)
    a = m.per_agent()
    assert (a["0"]["agent_collisions"], a["1"]["obstacle_collisions"], a["2"]["agent_collisions"]) == (
        1,
        2,
        1,
    )
    back = Metrics.from_state(json.loads(json.dumps(m.to_state())))
    assert back.totals() == t


def test_a_state_written_before_the_new_counters_still_loads():
    m = Metrics(tick_rate=10)
    m.record_tick(0, [0], [0], [0], [], [0], 1.0, present=1)
    st = json.loads(json.dumps(m.to_state()))
    st["total"], st["cum"] = st["total"][:7], st["cum"][:7]
    st["agents"] = {a: v[:7] for a, v in st["agents"].items()}
    st["seconds"] = {k: v[:7] for k, v in st["seconds"].items()}
    old = Metrics.from_state(st)
    assert old.totals()["collisions"] == 1 and old.totals()["agent_seconds"] == 0.0


def test_contacts_stuck_carts_and_deadlocks_are_tallied_per_run_second_and_agent():
    m = Metrics(tick_rate=10)
    for tick in range(25):  # carts 0 and 1 head-on from tick 0, deadlocked from tick 10; 2 stuck
        late = tick >= 10
        m.record_tick(
            tick,
            [0, 1, 2],
            [],
            [],
            [],
            [],
            1.0,
            present=3,
            blocked=[0, 1],
            stuck=[2],
            deadlocks=int(tick == 10),
            deadlocked=[0, 1] if late else [],
        )
    t = m.totals()
    assert (t["contacts"], t["stuck_seconds"], t["deadlocks"], t["deadlocked_seconds"]) == (50, 2.5, 1, 3.0)
    a = m.per_agent()
    assert (a["0"]["contacts"], a["0"]["deadlocked_seconds"], a["2"]["stuck_seconds"]) == (25, 1.5, 2.5)
    assert "deadlocks" not in a["0"]  # a group's figure: the run's only
    rows = [dict(zip(SERIES_HEADER, r)) for r in m.rows(final=True)]
    assert [r["contacts"] for r in rows] == [20, 20, 10] and [r["deadlocks"] for r in rows] == [0, 1, 0]
    assert [r["deadlocked_seconds"] for r in rows] == [0.0, 2.0, 1.0] and rows[2]["stuck_seconds"] == 0.5
    assert SERIES_HEADER[-4:] == ("contacts", "stuck_seconds", "deadlocks", "deadlocked_seconds")
    back = Metrics.from_state(json.loads(json.dumps(m.to_state())))
    assert back.totals() == t and back.per_agent() == a
    st = json.loads(json.dumps(m.to_state()))  # a state written before these counters: none
    st["total"], st["agents"] = st["total"][:10], {k: v[:10] for k, v in st["agents"].items()}
    old = Metrics.from_state(st)
    assert (old.totals()["contacts"], old.totals()["deadlocks"]) == (0, 0) and old.totals()["collisions"] == 0


def test_series_rows_per_simulated_second():
    m = Metrics(tick_rate=10)
    for tick in range(35):
        feed(m, tick, collided=(0,) if tick < 10 else ())
    rows = m.rows()  # seconds 0 and 1 are complete (tick 34 is in second 3)
    assert [r[0] for r in rows] == [0, 1]
    head = dict(zip(SERIES_HEADER, rows[0]))
    assert head["collisions"] == 10 and head["distance"] == 20.0 and head["collisions_per_distance"] == 0.5
    assert m.rows() == []  # each row once
    rest = m.rows(final=True)
    assert [r[0] for r in rest] == [2, 3]
    last = dict(zip(SERIES_HEADER, rest[-1]))
    assert last["cum_collisions"] == 10 and last["cum_distance"] == 70.0


def test_digest_depends_on_every_part():
    base = run_digest(b"w", {0: b"a", 1: b"b"})
    assert base == run_digest(b"w", {1: b"b", 0: b"a"})  # order of the map does not matter
    assert base != run_digest(b"x", {0: b"a", 1: b"b"})
    assert base != run_digest(b"w", {0: b"a", 1: b"c"})
    assert base != run_digest(b"w", {0: b"a", 2: b"b"})


def test_summary_keys_are_the_interface_s():
    # ../shared/interface.md, "The final summary": the tests of both transports check these
    from fleet.monitor.summary import SUMMARY_KEYS

    assert set(SUMMARY_KEYS) == {
        "run",
        "approach",
        "agents",
        "obstacles",
        "ticks",
        "sim_seconds",
        "wall_seconds",
        "collisions",
        "collision_events",
        "leaves",
        "distance",
        "collisions_per_distance",
        "deadline_misses",
        "processes",
        "rss_mb",
        "digest",
    }


def test_state_round_trip_continues_the_same_aggregation():
    a = Metrics(tick_rate=10.0)
    b = Metrics(tick_rate=10.0)
    for t in range(35):
        for m in (a, b):
            m.record_tick(t, [1, 2], [1] if t % 3 == 0 else [], [1] if t % 9 == 0 else [], [], [1, 2], 1.0)
            m.record_reward(2, t, 0.5 * t)
    assert a.rows() == b.rows() and len(a.rows()) == 0  # rows are returned once
    b = Metrics.from_state(
        json.loads(json.dumps(b.to_state()))
    )  # through a file, as a restarted monitor does
    for t in range(35, 60):
        for m in (a, b):
            m.record_tick(t, [1], [1], [], [2], [1], 1.0)
    later = a.rows(final=True)
    assert [r[0] for r in later] == [2, 3, 4, 5] and b.rows(final=True) == later
    assert a.totals() == b.totals() and a.per_agent() == b.per_agent()


def test_many_deciders_tick_after_tick_count_as_one_by_one():
    # a fleet's deciders are most often the same list tick after tick (their tallies are then
    # not looked up again); lists that change, shrink, reorder or name new agents count the same
    # as feeding each decision and reward alone
    import random

    rng = random.Random(4)
    fast, slow = Metrics(tick_rate=10), Metrics(tick_rate=10)
    ids = list(range(TALLY_CACHE_MIN))
    for t in range(120):
        if rng.random() < 0.4:  # new ones, a new order, some gone,
            ids = rng.sample(
                range(200), rng.randint(TALLY_CACHE_MIN - 20, 150)
            )  # some below the cache's size
        rewards = [rng.choice([-10.0, 10.0, 0.1, 55.5, None]) for _ in ids]
        fast.record_tick(t, list(ids), [], [], [], list(ids), 1.0)
        fast.record_rewards(t, list(ids), rewards)
        for aid, r in zip(ids, rewards):
            slow.record_tick(t, [aid], [], [], [], [aid], 1.0)
            if r is not None:
                slow.record_reward(aid, t, r)
    assert fast.agents == slow.agents and fast.total == slow.total  # every counter and sum, to the bit
    assert fast.total.rewards > 0 and len(fast.agents) == len(slow.agents) > 150
