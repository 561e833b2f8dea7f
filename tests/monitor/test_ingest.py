"""The monitor's ingestion rules and the dashboard's view model, without Zenoh."""

from fleet.monitor.ingest import Ingest
from fleet.monitor.metrics import Metrics
from fleet.monitor.view import DashboardView
from fleet.wire.messages import encode

CFG = {"world": {"n_obstacles": 250, "seed": 0}, "learner": {"approach": "cardinal"}, "clock": "lockstep"}


def ev(t, e=1, dec=(0, 1), col=(), rw=None, **kw):
    fields = dict(
        t=t,
        dec=list(dec),
        col=list(col),
        ent=[],
        left=[],
        mv=list(dec),
        step=1.0,
        rw=list(rw) if rw is not None else [1.0] * len(dec),
        late=0,
        miss=0,
        rej=0,
        obs=250,
        alive=2,
        e=e,
    )
    fields.update(kw)
    return encode("events", **fields)


def report(t, steps=10, final=False, rej=0):
    return encode("report", steps=steps, q="ab" * 32, coverage=3, rss=29.0, final=final, rej=rej, t=t)


def test_events_in_order_are_aggregated_once():
    i = Ingest(Metrics(10.0))
    assert all(i.event(ev(t, col=(0,) if t == 1 else ())) for t in range(3))
    assert not i.event(ev(2))  # a repeat
    assert not i.event(ev(5)) and not i.event(ev(6))  # a gap in an epoch: never (the world skips no tick)
    assert not i.event(b"\x00junk")  # not msgpack
    assert i.rejected == 4 and i.metrics.total.collisions == 1 and i.metrics.last_tick == 2


def test_a_late_monitor_counts_the_ticks_it_never_saw():
    i = Ingest(Metrics(10.0))
    assert not i.event(ev(40))  # a first tick after 0: taken once the next confirms it
    assert i.event(ev(41))
    assert i.events_missed == 40 and i.metrics.total.decisions == 4


def test_a_restarted_world_replays_ticks_that_are_counted_once():
    i = Ingest(Metrics(10.0))
    for t in range(10):
        i.event(ev(t, e=1))
    # the world died at tick 9 and resumed from its checkpoint at tick 5: a new epoch
    assert not i.event(ev(5, e=2)) and i.rejected == 1  # not before its token went
    i.world_gone()
    assert not any(i.event(ev(t, e=2)) for t in range(5, 10))  # already counted
    assert i.event(ev(10, e=2)) and i.metrics.total.decisions == 22 and i.events_missed == 0
    assert i.rejected == 1


def test_a_restarted_world_may_start_just_past_what_was_counted():
    i = Ingest(Metrics(10.0))
    for t in range(10):
        i.event(ev(t, e=1))
    i.world_gone()
    assert i.event(ev(11, e=2)) and i.events_missed == 1  # tick 10's events died with the world
    i.world_gone()
    assert not i.event(ev(500, e=3)) and i.rejected == 1  # a new epoch never jumps far ahead


def test_a_restarted_monitor_counts_the_ticks_it_was_down_for():
    m = Metrics(10.0)
    for t in range(5):
        m.record_tick(t, [0], [], [], [], [0], 1.0, 1)
    i = Ingest(m)
    i.resumed(rejected=3, events_missed=0)
    assert not i.event(ev(12)) and i.event(ev(13))
    assert i.events_missed == 7 and i.rejected == 3 and i.metrics.last_tick == 13


def test_a_forged_events_far_ahead_in_a_new_epoch_holds_nothing_up():
    # issue 13, item 3: a new epoch and a tick 4,000,000 ahead made the monitor skip every real
    # tick and refuse the real done
    i = Ingest(Metrics(125.0))
    for t in range(100):
        i.event(ev(t, e=1))
    assert not i.event(ev(4_000_100, e=99)) and not i.event(ev(4_000_101, e=99))  # a pair, even
    assert not i.event(ev(4_000_100, e=1)) and not i.event(ev(4_000_101, e=1))  # in the real epoch
    assert all(i.event(ev(t, e=1)) for t in range(100, 200))  # the real ticks go on
    assert i.metrics.last_tick == 199 and i.events_missed == 0
    done = dict(
        digest="00" * 32, obs=250, border=150, late=0, rej=0, wall=1.0, rss=50.0, reason="duration", miss=0
    )
    assert i.done_message(encode("done", t=200, **done))
    assert i.summary("r", CFG, "o", 1.0)["ticks"] == 200


def test_forged_events_that_do_not_fit_the_world_are_refused():
    i = Ingest(Metrics(125.0))
    i.event(ev(0))
    for bad in (
        ev(1, step=1e308),
        ev(1, dec=list(range(500_000)), alive=2),
        ev(1, dec=[0, 1], col=[0, 1, 2]),
        ev(1, rw=[1e300, 0.0]),
    ):
        assert not i.event(bad)
    assert i.rejected == 4 and len(i.metrics.agents) == 2
    st = i.status("r", CFG)
    assert all(
        v is None or not isinstance(v, float) or v == v and abs(v) != float("inf") for v in st.values()
    )


def test_a_drain_returns_however_many_events_are_queued():
    import queue

    i = Ingest(Metrics(10.0))
    q = queue.SimpleQueue()
    for t in range(250):
        q.put(ev(t))
    assert i.drain(q, most=100) == 100 and i.metrics.last_tick == 99
    assert i.drain(q, most=100) == 100 and i.drain(q, most=100) == 50 and i.drain(q) == 0


def test_reports_of_strangers_are_held_until_their_token():
    i = Ingest(Metrics(10.0))
    i.event(ev(0))
    i.report(7, report(0))
    assert 7 not in i.reports and i.rejected_total() == 1  # held, counted while held
    i.token(7, True)
    assert 7 in i.reports and i.rejected_total() == 0
    i.report(7, report(0, steps=5))  # the same tick: taken
    i.report(7, report(100_000, steps=5))  # far ahead of the world: refused
    assert i.rejected == 1


def hreport(ids, t, steps=10, final=False, rej=0, lost=()):
    extra = {"lost": list(lost)} if lost else {}
    return encode(
        "hreport",
        ids=list(ids),
        steps=[steps] * len(ids),
        q=bytes(range(32)) * len(ids),
        coverage=[3] * len(ids),
        t=[t] * len(ids),
        rss=61.0,
        final=final,
        rej=rej,
        **extra,
    )


def test_a_host_s_reports_count_as_its_learners_own_and_only_for_the_learners_it_carries():
    i = Ingest(Metrics(10.0))
    i.event(ev(0))
    for aid in (0, 1):
        i.token(aid, True, host="h0")
    i.token(2, True)  # agent 2: its own process
    entries = i.host_report("h0", hreport([0, 1], 0, rej=3, lost=[1]))
    assert [aid for aid, _ in entries] == [0, 1]
    assert i.reports[0]["q"] == bytes(range(32)).hex() and i.reports[0]["steps"] == 10
    assert i.reports[1].get("lost") and not i.reports[0].get("lost")
    assert i.rejected_total() == 3  # the host's count, once (not once per learner)
    i.host_report("h1", hreport([0], 0, steps=99))  # another host for h0's learner: refused
    i.host_report("h0", hreport([2], 0, steps=99))  # h0 for agent 2, which speaks for itself
    assert i.reports[0]["steps"] == 10 and 2 not in i.reports and i.rejected == 2
    i.host_report("h0", hreport([0, 1], 100_000))  # far ahead of the world: refused, each
    i.host_report("h0", b"\x00junk")  # not msgpack
    assert i.rejected == 5
    s = i.summary("r1", CFG, "runs/r1", 35.0)
    assert s["checkpoints_lost"] == [1]


def test_a_host_s_report_for_a_learner_not_seen_yet_waits_for_its_token_and_carrier():
    i = Ingest(Metrics(10.0))
    i.event(ev(0))
    i.host_report("h0", hreport([5, 6], 0))
    assert not i.reports and len(i.held) == 2
    i.token(5, True, host="h0")  # its carrier: taken
    i.token(6, True, host="h9")  # another carrier: the held report is refused
    assert 5 in i.reports and 6 not in i.reports and i.rejected == 1


def test_an_older_report_is_refused_but_a_restarted_learner_s_first_is_taken():
    i = Ingest(Metrics(10.0))
    i.token(3, True)
    for t in range(60):
        i.event(ev(t))
    i.report(3, report(50))
    i.report(3, report(40, steps=4))  # older, with steps: refused
    assert i.rejected == 1 and i.reports[3]["t"] == 50
    i.report(3, report(10, steps=0))  # a restarted learner's first report
    assert i.reports[3]["t"] == 10


def test_done_ends_only_this_run_and_the_summary_takes_the_reports():
    i = Ingest(Metrics(10.0))
    for t in range(20):
        i.event(ev(t))
    done = dict(
        digest="00" * 32, obs=250, border=150, late=0, rej=0, wall=1.0, rss=50.0, reason="duration", miss=0
    )
    assert not i.done_message(encode("done", t=5, **done))  # earlier than the events: another run's
    assert i.done_message(encode("done", t=20, **done))
    i.token(0, True)
    i.token(1, True)
    i.token(2, True)  # a bare token: it never reports
    i.report(0, report(20, final=True))
    i.report(1, report(19))
    assert i.members() == {0, 1} and not i.finals_in(i.members())
    i.report(1, report(20, final=True))
    assert i.finals_in(i.members())
    s = i.summary("r1", CFG, "runs/r1", 35.0)
    assert s["ticks"] == 20 and s["agents"] == 2 and s["digest"] and s["rss_mb"]["agent_max"] == 29.0
    st = i.status("r1", CFG)
    assert st["done"] and st["tick"] == 20 and st["agents_alive"] == 2  # the world's count (events' alive)


def snap(tick=3, colour="#ff0000", obstacles=None, **agents):
    a = {
        "id": [0],
        "xy": [[10.0, 20.0]],
        "colour": [colour],
        "heading": [90.0],
        "waiting": [False],
        "colliding": [False],
        **agents,
    }
    o = obstacles if obstacles is not None else {"id": [1], "xy": [[1, 2]], "r": [5], "border": [False]}
    return encode("snapshot", tick=tick, size=[100.0, 80.0], obstacles=o, agents=a)


def test_the_view_builds_frames_and_forgets_a_malformed_snapshot():
    v = DashboardView("cardinal", 16)
    assert "world" not in v.frame({"tick": 0}, {}, set())
    v.snapshot(snap())
    f = v.frame({"tick": 3}, {0: {"coverage": 1, "rss": 28.0, "steps": 3}}, {0})
    assert (
        f["world"]["tick"] == 3 and f["trails"] == {"0": [(10.0, 20.0)]} and f["reports"]["0"]["steps"] == 3
    )
    v.chart_point(
        {
            "tick": 10,
            "sim_seconds": 0.1,
            "collisions": 1,
            "leaves": 0,
            "collisions_per_distance": 0.1,
            "deadline_misses": 0,
        },
        now=1e9,
    )
    assert len(v.frame({}, {}, set())["chart"]) == 1


def test_forged_snapshots_never_reach_a_frame():
    # issue 13, items 2 and 6: an agent's colour carrying markup, obstacles: {} (killed the
    # frame task), lists that disagree, a position that is not finite
    v = DashboardView("cardinal", 16)
    v.snapshot(snap())
    v.frame({}, {}, set())
    forged = [
        snap(4, colour='red"><img src=x onerror=alert(1)>'),
        snap(5, obstacles={}),
        snap(6, xy=[[float("nan"), 1.0]]),
        snap(7, id=[0, 1]),
        snap(8, misses=[1, 2, 3]),
    ]
    for k, data in enumerate(forged, 1):
        v.snapshot(data)
        assert v.frame({}, {}, set())["world"]["tick"] == 3 and v.rejected == k  # the last good one stays


def test_q_tables_are_kept_only_for_known_agents_of_this_run_s_shape():
    v = DashboardView("cardinal", 16)
    good = encode("qtable", approach="cardinal", states=16, q=[0.0] * 64, visits=[0] * 16)
    v.qtable(0, good, known=True)
    v.qtable(9, good, known=False)  # a stranger
    v.qtable(1, encode("qtable", approach="cardinal", states=500, q=[0.0] * 2000, visits=[0] * 500))
    v.qtable(2, encode("qtable", approach="cardinal", states=16, q=[0.0] * 10, visits=[0] * 16))
    assert set(v.qtables) == {0} and v.rejected == 3


def test_the_largest_well_formed_events_message_fits_max_events_bytes():
    # what the monitor's callback refuses uncopied is more than any world can send
    from fleet.wire.messages import MAX_AGENT_ID, MAX_AGENTS, MAX_EVENTS_BYTES, MAX_STEP, decode

    ids = list(range(MAX_AGENT_ID - MAX_AGENTS + 1, MAX_AGENT_ID + 1))
    big = encode(
        "events",
        t=2**62 - 1,
        dec=ids,
        col=ids,
        colo=ids,
        ent=ids,
        left=ids,
        mv=ids,
        step=MAX_STEP * 0.999,
        rw=[-123456.789e300 / 1e300] * MAX_AGENTS,
        late=2**62 - 1,
        miss=2**62 - 1,
        rej=2**62 - 1,
        obs=2**62 - 1,
        alive=MAX_AGENTS,
        stale=2**62 - 1,
        e=2**62 - 1,
        blk=ids,
        stk=ids,
        dl=MAX_AGENTS,
        dlk=ids,
    )
    assert decode("events", big)["t"] == 2**62 - 1
    assert len(big) <= MAX_EVENTS_BYTES < len(big) + 8192


def test_the_dashboard_is_watched_while_a_page_asks_for_frames():
    from fleet.monitor.view import Watch

    now = [100.0]
    w = Watch(5.0, now=lambda: now[0])
    assert w.watched()  # a new run: watched at first
    now[0] = 104.9
    assert w.watched()
    now[0] = 105.0
    assert not w.watched()  # nobody asked for 5 s
    w.seen()
    now[0] = 109.0
    assert w.watched()  # a page asked again
