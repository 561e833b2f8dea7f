"""Goals (fleet.agent.goals): the goal's sector, potential-based shaping, the goal's look-ahead
and the reactive baseline's rules."""

import math

import pytest

from fleet.agent.reactive import ReactiveController
from fleet.rules.goal import goal_after, goal_sector, shaping
from fleet.rules.lookahead import Motion
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT


@pytest.mark.parametrize(
    "bearing, sector",
    [(0.0, 0), (22.4, 0), (22.5, 1), (90.0, 2), (180.0, 4), (270.0, 6), (337.4, 7), (337.5, 0), (359.999, 0)],
)
def test_goal_sectors_are_centred_on_the_heading_clockwise(bearing, sector):
    assert goal_sector(bearing) == sector


def test_every_bearing_has_a_sector():
    assert {goal_sector(b / 10) for b in range(3600)} == set(range(8))


def test_shaping_rewards_getting_closer_and_sums_to_the_potential_difference():
    assert shaping(100.0, 99.0, 1.0, 100.0) == pytest.approx(0.01)
    assert shaping(100.0, 101.0, 1.0, 100.0) < 0
    # with gamma = 1 the shaping along any path telescopes to Phi(end) - Phi(start)
    path = [300.0, 280.0, 290.0, 150.0, 10.0]
    assert sum(shaping(a, b, 1.0, 100.0) for a, b in zip(path, path[1:])) == pytest.approx(
        (300.0 - 10.0) / 100.0
    )


def test_the_goals_look_ahead_is_the_geometry_of_formulas_3_and_4():
    m = Motion(speed=2.0, turn_deg=10.0)
    b, d = goal_after(0.0, 50.0, KEEP_GOING, m)  # straight at it: 2 px closer, still dead ahead
    assert (b, d) == (0.0, 48.0)
    b, d = goal_after(90.0, 50.0, TURN_RIGHT, m)  # turning towards it: it is now 80 degrees off
    assert d == pytest.approx(
        math.dist((0, 0), (50 * math.cos(math.radians(80)) - 2, 50 * math.sin(math.radians(80))))
    )
    assert 80 < b < 83
    assert goal_after(123.0, 45.0, WAIT, m) == (123.0, 45.0)


def test_the_reactive_controller_heads_for_the_goal_and_turns_away_or_waits():
    c = ReactiveController(Motion(1.0, 10.0))
    assert c.decide([], [], 2.0) == KEEP_GOING
    assert c.decide([], [], 90.0) == TURN_RIGHT and c.decide([], [], 270.0) == TURN_LEFT
    assert c.decide([20.0], [25.0], 0.0) == TURN_LEFT  # something ahead on the right: left
    assert c.decide([340.0], [25.0], 0.0) == TURN_RIGHT  # ahead on the left: right
    assert c.decide([90.0], [5.0], 0.0) == KEEP_GOING  # beside it, not ahead: on to the goal
    assert c.decide([5.0, 350.0], [28.0, 10.0], 0.0) == WAIT  # the nearer one ahead is within 12 px
    assert ReactiveController(Motion(1.0, 10.0), wait_enabled=False).decide([5.0], [10.0], 0.0) == TURN_LEFT


def test_the_reactive_controller_waits_a_while_at_most_and_keeps_off_what_it_turned_from():
    c = ReactiveController(Motion(1.0, 10.0), patience=3, detour=2)
    blocked = ([0.0], [8.0])
    assert [c.decide(*blocked, 0.0) for _ in range(4)] == [
        WAIT,
        WAIT,
        WAIT,
        TURN_LEFT,
    ]  # an obstacle never moves
    assert [c.decide([], [], 90.0) for _ in range(3)] == [
        KEEP_GOING,
        KEEP_GOING,
        TURN_RIGHT,
    ]  # the detour, then the goal


def test_the_reactive_controller_s_bumper_turns_it_away_from_what_it_met_on_any_side():
    # contact block: a cart beside it (outside the cone ahead) blocks a move towards it
    c = ReactiveController(Motion(1.0, 10.0), detour=2)
    assert c.decide([80.0], [10.0], 0.0) == KEEP_GOING  # not ahead: it would go on
    c.bumped()
    assert c.decide([80.0, 300.0], [10.0, 40.0], 0.0) == TURN_LEFT  # the nearest, on its right: left
    assert [c.decide([], [], 90.0) for _ in range(3)] == [KEEP_GOING, KEEP_GOING, TURN_RIGHT]  # the detour
    c.bumped()
    assert c.decide([200.0], [10.0], 0.0) == TURN_RIGHT  # on its left: right
    c.bumped()
    assert c.decide([], [], 0.0) == KEEP_GOING  # nothing in its scan: the plain rule


def test_a_goal_directed_learner_s_state_is_the_approach_s_times_the_goal_s_sector():
    from fleet.agent.learner import build_learner
    from fleet.wire.learner_config import LearnerConfig, n_states_of

    world = {"speed": 1.0, "turn_deg": 10.0, "seed": 3, "sensor_range": 100.0}
    for approach, base in (("cardinal", 16), ("angle-distance", 500)):
        cfg = LearnerConfig(approach=approach, goal=True, shaping=2.0)
        lr = build_learner(world, cfg, 0)
        assert lr.q.n_states == n_states_of(cfg.to_dict()) == base * 8
        plain = build_learner(world, LearnerConfig(approach=approach), 0)
        d = lr.step([30.0], [50.0], None, goal=[93.0, 40.0])  # the goal in sector 2 (67.5-112.5 degrees)
        p = plain.step([30.0], [50.0])
        assert d.state == p.state * 8 + 2 and d.state // 8 == p.state
        # the reward: the approach's, plus the shaping toward the goal after the action
        gb1, gd1 = goal_after(93.0, 40.0, d.action, lr.motion)
        assert d.reward == pytest.approx(p.reward + 2.0 * shaping(40.0, gd1, 0.8, 100.0))
        assert d.next_state % 8 == goal_sector(gb1)


def test_the_reactive_baseline_behind_the_learner_interface_reads_the_goal_and_never_learns():
    from fleet.agent.learner import build_learner, learner_class
    from fleet.wire.learner_config import LearnerConfig, reads_goal

    cfg = LearnerConfig(learner="reactive")
    assert reads_goal(cfg) and reads_goal(LearnerConfig(goal=True)) and not reads_goal(LearnerConfig())
    lr = build_learner({"speed": 1.0, "turn_deg": 10.0, "seed": 3, "sensor_range": 100.0}, cfg, 0)
    assert learner_class("reactive") is type(lr)
    before = lr.q.digest()
    assert lr.step([], [], None, goal=[90.0, 30.0]).action == TURN_RIGHT
    assert lr.step([], [], None, goal=[0.0, 30.0]) == (KEEP_GOING, 0.0, 0, 0)
    assert lr.q.digest() == before and lr.steps == 2


def test_a_goal_directed_learner_starts_from_its_own_saved_table(tmp_path):
    # (a checkpoint, --qtables, a warm-up: the table is the encoder's states times the 8 sectors)
    from fleet.agent.learner import build_learner, check_initial_tables, load_initial
    from fleet.wire.learner_config import LearnerConfig

    world = {"speed": 1.0, "turn_deg": 10.0, "seed": 3, "sensor_range": 100.0}
    cfg = LearnerConfig(approach="cardinal", goal=True)
    lr = build_learner(world, cfg, 0)
    for _ in range(20):
        lr.step([30.0], [50.0], None, goal=[93.0, 40.0])
    lr.q.save(tmp_path / "agent-0.qtable", "cardinal", {"agent": 0})
    again = build_learner(world, cfg, 0)
    assert load_initial(again, tmp_path / "agent-0.qtable")["agent"] == 0
    assert again.q.digest() == lr.q.digest() and again.q.n_states == 16 * 8
    assert check_initial_tables(tmp_path, cfg, [0]) == 1


def test_the_delivery_reward_goes_to_the_decision_that_delivered_and_to_none_other():
    # a goal-directed learner with --delivery-reward W: the scan after the one whose task was
    # LOADED (2) and is no longer says the last decision's action delivered the bag; that
    # update gets alpha * W more, which is what a reward r + W would have given it
    from fleet.agent.learner import build_learner
    from fleet.wire.learner_config import LearnerConfig

    world = {"speed": 1.0, "turn_deg": 10.0, "seed": 3, "sensor_range": 100.0}
    scans = [
        ([30.0], [50.0], [93.0, 40.0], 1),
        ([200.0], [70.0], [10.0, 20.0], 2),
        ([100.0], [20.0], [0.0, 5.0], 2),
        ([40.0], [60.0], [180.0, 90.0], 0),
        ([300.0], [30.0], [90.0, 60.0], 0),
    ]

    def run(delivery, alpha, jobs=True):
        lr = build_learner(
            world, LearnerConfig(approach="cardinal", goal=True, delivery=delivery, alpha=alpha), 0
        )
        entries = []
        for b, d, g, job in scans:
            dec = lr.step(b, d, None, goal=g, **({"job": job} if jobs else {}))
            entries.append(dec.state * 4 + dec.action)
        return lr.q.q, entries

    for alpha in (1.0, 0.5):
        base, entries = run(0.0, alpha)
        with_w, same = run(100.0, alpha)
        assert same == entries  # (the reward moves only the table: the same choices here)
        delivered = entries[2]  # the third decision, the last while loaded
        diff = [i for i, (a, b) in enumerate(zip(base, with_w)) if a != b]
        assert diff == [delivered] and with_w[delivered] == pytest.approx(base[delivered] + alpha * 100.0)
        assert run(0.0, alpha, jobs=False)[0] == base  # no reward: the task changes nothing
    with pytest.raises(Exception, match="delivery must be a number"):
        LearnerConfig(delivery=float("nan"))
