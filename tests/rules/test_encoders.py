"""Formulas (1)-(4), Algorithms 2 and 3, and the partition index of Fig. 3, with worked numbers."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleet.rules import make_encoder
from fleet.rules.angle_distance import AngleDistanceEncoder
from fleet.rules.cardinal import CardinalEncoder, Partitions, partition_of
from fleet.rules.lookahead import Motion, relative
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.errors import ConfigError

AD = AngleDistanceEncoder()
M = Motion(speed=1.0, turn_deg=10.0)


def seen(angle, distance, action=WAIT):
    """``transition`` of a scan of one object."""
    return AD.transition([angle], [distance], action, M)


@pytest.mark.parametrize(
    "angle,distance,expected",
    [
        (100.0, 37.0, (6, 7)),  # (1) int(100/360*24) = 6, (2) int(37/100*19) = 7
        (0.0, 0.0, (0, 0)),
        (14.9, 5.2, (0, 0)),  # first 15 degree row, first 5 px column
        (15.0, 5.3, (1, 1)),
        (359.99, 99.99, (23, 18)),  # the last angle row an object reaches; d < 100 never hits 19
    ],
)
def test_formulas_1_and_2(angle, distance, expected):
    s, s1, _ = seen(angle, distance)
    assert divmod(s, 20) == expected and s1 == s  # Wait: the prediction is the observation


def test_nothing_in_range_is_last_column_with_reward_of_range():
    assert AD.transition([], [], KEEP_GOING, M) == (19, 19, 100.0)
    assert seen(10.0, 100.0, KEEP_GOING) == (19, 19, 100.0)  # at the range: not seen, nor moved


def test_observe_takes_the_nearest():
    s, _, r = AD.transition([10.0, 200.0, 300.0], [50.0, 12.5, 80.0], WAIT, M)
    assert divmod(s, 20) == (13, 2) and r == 10.0  # (200, 12.5): 12.5 px is inside the safe distance
    # the first of equal nearest ones, as min() keeps
    assert AD.transition([10.0, 200.0], [30.0, 30.0], WAIT, M)[0] == seen(10.0, 30.0)[0]


def test_lookahead_keep_going_formulas_3_and_4():
    # Obstacle straight to the right (bearing 90, 50 px). One step forward puts it at
    # D = (-1, 50): d = sqrt(2501), a = atan2(50, -1) clockwise from the heading.
    a1, d1 = relative(90.0, 50.0, 0.0, 1.0)
    assert d1 == pytest.approx(math.sqrt(2501))
    assert a1 == pytest.approx(math.degrees(math.atan2(50, -1)))  # 91.1458
    assert a1 == pytest.approx(91.1458, abs=1e-4)
    # the state and reward of the prediction are its own
    assert seen(90.0, 50.0, KEEP_GOING)[1:] == (seen(a1, d1)[0], d1)


def test_lookahead_turn_right_rotates_v_then_moves():
    a1, d1 = relative(90.0, 50.0, 10.0, 1.0)
    t = math.radians(10)
    dx, dy = -math.cos(t), 50 - math.sin(t)
    assert d1 == pytest.approx(math.hypot(dx, dy))  # 49.83608
    assert a1 == pytest.approx(math.degrees(math.atan2(dy, dx)) - 10)  # 81.1323
    assert seen(90.0, 50.0, TURN_RIGHT)[1:] == (seen(a1, d1)[0], d1)
    left, _ = relative(90.0, 50.0, -10.0, 1.0)
    assert left == pytest.approx(100.0, abs=1.2)  # turning away: the obstacle falls behind
    assert seen(90.0, 50.0, TURN_LEFT)[1] == seen(*relative(90.0, 50.0, -10.0, 1.0))[0]


def test_lookahead_wait_does_not_move():
    # exactly: no trigonometry round trip, the reward the distance itself
    assert seen(33.0, 42.0) == (seen(33.0, 42.0)[0],) * 2 + (42.0,)


@given(st.floats(0, 359.999999), st.floats(0, 99.999))
def test_wait_predicts_the_current_state_unchanged(angle, distance):
    s, s1, _ = seen(angle, distance)
    assert s1 == s
    for mode in ("paper", "geometric"):
        enc = CardinalEncoder(mode)
        o = enc.observe([angle], [distance])
        assert enc.state(enc.lookahead(o, WAIT, M)) == enc.state(o)


@pytest.mark.parametrize("bearing", [0.0, 90.0, 135.0, 180.0, 270.0, 359.0])
def test_an_object_at_distance_0(bearing):
    # an agent on top of an obstacle (the sensor says d = 0): a defined observation (state
    # (a', 0)), Wait predicts it unchanged, and a move predicts the object one step behind,
    # whatever the bearing was (the point is where the agent is): no NaN, no sign-of-zero
    # accident (atan2 of -0.0 and +0.0 would give 0 or 180 by the zeros' signs)
    s, s1, r = seen(bearing, 0.0)
    assert divmod(s, 20) == (int(bearing / 360 * 24), 0) and s1 == s and r == -10.0
    for a in (KEEP_GOING, TURN_LEFT, TURN_RIGHT):
        a1, d1 = relative(bearing, 0.0, (a == TURN_RIGHT) * 10.0 - (a == TURN_LEFT) * 10.0, 1.0)
        assert d1 == pytest.approx(1.0) and a1 == pytest.approx(180.0) and math.isfinite(a1)
        assert seen(bearing, 0.0, a)[1:] == (seen(a1, d1)[0], -10.0)
    geo = CardinalEncoder("geometric")
    o = geo.observe([bearing], [0.0])
    assert geo.lookahead(o, WAIT, M) == o
    for a in (KEEP_GOING, TURN_LEFT, TURN_RIGHT):
        assert geo.lookahead(o, a, M).counts == (0, 0, 1, 0)  # one step later: behind (Rear)
    paper = CardinalEncoder("paper")
    o = paper.observe([bearing], [0.0])
    assert paper.lookahead(o, WAIT, M) == o


def test_a_prediction_landing_exactly_on_the_object_has_bearing_0():
    # the object 1 px straight ahead, one step forward: D_{t+1} = (0, 0) (signed zeros
    # either way), d = 0 and the bearing 0 by definition
    assert relative(0.0, 1.0, 0.0, 1.0) == (0.0, 0.0)
    assert seen(0.0, 1.0, KEEP_GOING)[1:] == (0, -10.0)
    assert CardinalEncoder("geometric").lookahead(
        CardinalEncoder("geometric").observe([0.0], [1.0]), KEEP_GOING, M
    ).counts == (1, 0, 0, 0)


def test_lookahead_head_on_approach():
    a1, d1 = relative(0.0, 15.0, 0.0, 1.0)
    assert d1 == pytest.approx(14.0) and a1 == pytest.approx(0.0)


@pytest.mark.parametrize(
    "d,reward",
    [(0.0, -10.0), (9.99, -10.0), (10.0, 10.0), (19.99, 10.0), (20.0, 20.0), (55.5, 55.5)],
    ids=lambda v: str(v),
)
def test_algorithm_2(d, reward):
    assert seen(0.0, d)[2] == reward


@given(st.lists(st.tuples(st.floats(0, 359.999999), st.floats(0, 99.999)), max_size=40))
def test_angle_distance_state_in_range(scan):
    b = [x[0] for x in scan]
    d = [x[1] for x in scan]
    for a in (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT):
        s, s1, _ = AD.transition(b, d, a, M)
        assert 0 <= s < 500 and 0 <= s1 < 500


# ------------------------------------------------------------------ cardinal partitions
@pytest.mark.parametrize(
    "bearing,part",
    [
        (0, 0),
        (44.9, 0),
        (315, 0),
        (359.9, 0),
        (45, 1),
        (90, 1),
        (134.9, 1),
        (135, 2),
        (180, 2),
        (225, 3),
        (270, 3),
        (314.9, 3),
    ],
)
def test_partition_sectors(bearing, part):
    assert partition_of(bearing) == part


@given(st.tuples(*[st.booleans()] * 4), st.integers(1, 3))
def test_partition_index_is_binary_of_flags(flags, per):
    # Fig. 3: 0/1 per partition, clockwise from Front, read as a binary number.
    centres = (0.0, 90.0, 180.0, 270.0)
    bearings = [c for c, f in zip(centres, flags) for _ in range(per) if f]
    enc = CardinalEncoder()
    s = enc.state(enc.observe(bearings, [50.0] * len(bearings)))
    assert s == int("".join("1" if f else "0" for f in flags), 2)


@given(st.lists(st.floats(0, 359.999999), max_size=40), st.sampled_from(["paper", "geometric"]))
def test_cardinal_state_in_range(bearings, mode):
    enc = CardinalEncoder(mode)
    obs = enc.observe(bearings, [30.0] * len(bearings))
    assert 0 <= enc.state(obs) < 16
    for a in (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT):
        assert 0 <= enc.state(enc.lookahead(obs, a, M)) < 16


def test_paper_lookahead_rotates_partitions_fig_5():
    enc = CardinalEncoder("paper")
    obs = Partitions((2, 0, 1, 3))  # F, R, B, L
    assert enc.lookahead(obs, TURN_LEFT, M).counts == (3, 2, 0, 1)  # Left comes to the Front
    assert enc.lookahead(obs, TURN_RIGHT, M).counts == (0, 1, 3, 2)  # Right comes to the Front
    assert enc.lookahead(obs, KEEP_GOING, M).counts == (2, 0, 1, 3)
    assert enc.lookahead(obs, WAIT, M).counts == (2, 0, 1, 3)


def test_algorithm_3():
    enc = CardinalEncoder()
    assert enc.reward(Partitions((0, 4, 4, 4))) == 5.0
    assert enc.reward(Partitions((2, 0, 0, 0))) == -2.0
    # after a left turn the 3 obstacles on the Left are in Front: -3
    assert enc.reward(enc.lookahead(Partitions((0, 0, 0, 3)), TURN_LEFT, M)) == -3.0


def test_geometric_lookahead_moves_points():
    enc = CardinalEncoder("geometric")
    # an obstacle at bearing 50 (Right) seen at 10 px: turning left by 10 puts it at 60;
    # turning right by 10 brings it to ~40, i.e. into Front.
    obs = enc.observe([50.0], [10.0])
    assert enc.lookahead(obs, TURN_LEFT, M).counts == (0, 1, 0, 0)
    assert enc.lookahead(obs, TURN_RIGHT, M).counts[0] == 1


def test_make_encoder_rejects_unknown():
    with pytest.raises(ConfigError, match="approach must be one of"):
        make_encoder("polar")
    with pytest.raises(ConfigError, match="lookahead"):
        CardinalEncoder("magic")


# --------------------------------------------------------------- finer partitions (section 5.1)
@pytest.mark.parametrize("n", [4, 8])
def test_n_partitions_are_sectors_centred_on_front_then_clockwise(n):
    w = 360.0 / n
    for p in range(n):
        centre = p * w
        assert partition_of(centre % 360.0, n) == p
        assert partition_of((centre + w / 2 - 1e-6) % 360.0, n) == p
        assert partition_of((centre - w / 2) % 360.0, n) == p  # a sector holds its lower edge
    assert partition_of(359.999, n) == 0 and partition_of(w / 2, n) == 1


@pytest.mark.parametrize("n, levels, states", [(4, 2, 16), (4, 3, 81), (8, 2, 256), (8, 3, 6561)])
def test_levels_and_partitions_give_k_to_the_n_states_read_as_digits(n, levels, states):
    enc = CardinalEncoder(partitions=n, levels=levels, few_max=2)
    assert enc.n_states == states
    w = 360.0 / n
    # partition p holds p objects: levels 0, 1 (a few: 1-2) or 2 (many: 3+) with 3 levels
    bearings = [p * w for p in range(n) for _ in range(p)]
    obs = enc.observe(bearings, [50.0] * len(bearings))
    assert obs.counts == tuple(range(n))
    digits = [0 if p == 0 else (1 if levels == 2 or p <= 2 else 2) for p in range(n)]
    assert enc.state(obs) == sum(d * levels ** (n - 1 - i) for i, d in enumerate(digits))
    assert enc.state(enc.observe([], [])) == 0
    full = enc.observe([p * w for p in range(n) for _ in range(5)], [50.0] * (5 * n))
    assert enc.state(full) == states - 1  # every partition at its top level: the last state


@pytest.mark.parametrize("n", [4, 8])
@pytest.mark.parametrize("levels", [2, 3])
def test_the_paper_s_rotation_moves_every_partition_by_one_per_turn(n, levels):
    enc = CardinalEncoder(partitions=n, levels=levels)
    counts = tuple(range(10, 10 + n))
    obs = Partitions(counts)
    left, right = enc.lookahead(obs, TURN_LEFT, M).counts, enc.lookahead(obs, TURN_RIGHT, M).counts
    assert left[0] == counts[-1] and left[1:] == counts[:-1]  # the partition on the left comes to the Front
    assert right[-1] == counts[0] and right[:-1] == counts[1:]  # the one on the right comes to the Front
    assert enc.lookahead(enc.lookahead(obs, TURN_LEFT, M), TURN_RIGHT, M).counts == counts
    assert enc.lookahead(obs, KEEP_GOING, M) == obs and enc.lookahead(obs, WAIT, M) == obs
    if n == 4 and levels == 2:  # the paper's Fig. 5, as before
        assert enc.lookahead(Partitions((2, 0, 1, 3)), TURN_LEFT, M).counts == (3, 2, 0, 1)


@pytest.mark.parametrize("n", [4, 8])
@pytest.mark.parametrize("levels", [2, 3])
def test_the_geometric_look_ahead_bins_the_moved_points_into_n_partitions(n, levels):
    enc = CardinalEncoder("geometric", partitions=n, levels=levels)
    w = 360.0 / n
    obs = enc.observe([w / 2 + 2.0], [10.0])  # just clockwise of the Front sector's edge: partition 1
    assert obs.counts[1] == 1
    assert enc.lookahead(obs, TURN_LEFT, M).counts[1] == 1  # turning left moves it further clockwise
    assert enc.lookahead(obs, TURN_RIGHT, M).counts[0] == 1  # turning right brings it into the Front
    assert enc.lookahead(obs, WAIT, M) == obs


@given(
    st.lists(st.tuples(st.floats(0, 359.999999), st.floats(0, 99.9)), max_size=30),
    st.sampled_from([4, 8]),
    st.sampled_from([2, 3]),
    st.booleans(),
    st.sampled_from(["paper", "geometric"]),
    st.integers(0, 30),
)
def test_every_finer_state_is_in_range_and_wait_keeps_it(scan, n, levels, second, mode, n_obs):
    enc = CardinalEncoder(mode, partitions=n, levels=levels, second_sensor=second)
    b, d = [x for x, _ in scan], [y for _, y in scan]
    obs = enc.observe(b, d, n_obs) if second else enc.observe(b, d)
    s = enc.state(obs)
    assert 0 <= s < enc.n_states
    assert enc.state(enc.lookahead(obs, WAIT, M)) == s
    for a in (KEEP_GOING, TURN_LEFT, TURN_RIGHT):
        assert 0 <= enc.state(enc.lookahead(obs, a, M)) < enc.n_states


def test_the_second_sensor_tells_agents_from_obstacles_in_each_partition():
    enc = CardinalEncoder(second_sensor=True)  # 3 values a partition: none, obstacles only, with an agent
    assert enc.n_states == 81
    # Front: an obstacle; Right: an obstacle and an agent; Rear: nothing; Left: an agent. The
    # world lists a scan's obstacles first: the first 2 entries are obstacles.
    obs = enc.observe([0.0, 90.0, 91.0, 270.0], [30.0] * 4, 2)
    assert obs.counts == (1, 2, 0, 1) and obs.agents == (0, 1, 0, 1)
    assert enc.state(obs) == 1 * 27 + 2 * 9 + 0 * 3 + 2
    assert (
        enc.state(enc.observe([0.0, 90.0, 91.0, 270.0], [30.0] * 4, 4)) == 1 * 27 + 1 * 9 + 0 + 1
    )  # all obstacles
    left = enc.lookahead(obs, TURN_LEFT, M)  # the agent on the Left comes to the Front
    assert left.counts == (1, 1, 2, 0) and left.agents == (1, 0, 1, 0) and enc.reward(left) == -1.0
    geo = CardinalEncoder("geometric", second_sensor=True)
    g = geo.observe([50.0, 200.0], [10.0, 40.0], 1)  # an obstacle on the Right, an agent behind
    assert geo.lookahead(g, TURN_RIGHT, M).agents == (0, 0, 1, 0)  # the agent stays an agent when points move
    three = CardinalEncoder(levels=3, few_max=1, second_sensor=True)  # 5 values: none, few/many x kind
    assert three.n_states == 625
    assert three.state(three.observe([0.0, 0.0], [5.0, 6.0], 1)) == 4 * 125  # many, with an agent
    with pytest.raises(ConfigError, match="second sensor"):
        enc.observe([0.0], [1.0])  # without the world's count


def test_finer_partitions_are_refused_where_they_cannot_work():
    from fleet.wire.learner_config import LearnerConfig

    for kwargs, says in (
        ({"partitions": 1}, "partitions"),
        ({"partitions": 17}, "partitions"),
        ({"levels": 4}, "levels"),
        ({"few_max": 0}, "few_max"),
    ):
        with pytest.raises(ConfigError, match=says):
            CardinalEncoder(**kwargs)
        with pytest.raises(ConfigError, match=says):
            LearnerConfig(approach="cardinal", **kwargs)
    with pytest.raises(ConfigError, match="cardinal approach"):
        LearnerConfig(levels=3)  # angle-distance has no partitions
    with pytest.raises(ConfigError, match="more than a Q-table holds"):
        LearnerConfig(approach="cardinal", partitions=8, levels=3, second_sensor=True)  # 5^8 states
