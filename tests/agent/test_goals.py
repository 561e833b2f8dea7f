"""Goals (fleet.agent.goals): the goal's sector, potential-based shaping, the goal's look-ahead
and the reactive baseline's rules."""

import math

import pytest

from fleet.agent.encoders import Motion
from fleet.agent.goals import ReactiveController, goal_after, goal_sector, shaping
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT


@pytest.mark.parametrize("bearing, sector", [(0.0, 0), (22.4, 0), (22.5, 1), (90.0, 2), (180.0, 4), (270.0, 6),
                                             (337.4, 7), (337.5, 0), (359.999, 0)])
def test_goal_sectors_are_centred_on_the_heading_clockwise(bearing, sector):
    assert goal_sector(bearing) == sector


def test_every_bearing_has_a_sector():
    assert {goal_sector(b / 10) for b in range(3600)} == set(range(8))


def test_shaping_rewards_getting_closer_and_sums_to_the_potential_difference():
    assert shaping(100.0, 99.0, 1.0, 100.0) == pytest.approx(0.01)
    assert shaping(100.0, 101.0, 1.0, 100.0) < 0
    # with gamma = 1 the shaping along any path telescopes to Phi(end) - Phi(start)
    path = [300.0, 280.0, 290.0, 150.0, 10.0]
    assert sum(shaping(a, b, 1.0, 100.0) for a, b in zip(path, path[1:])) == pytest.approx((300.0 - 10.0) / 100.0)


def test_the_goals_look_ahead_is_the_geometry_of_formulas_3_and_4():
    m = Motion(speed=2.0, turn_deg=10.0)
    b, d = goal_after(0.0, 50.0, KEEP_GOING, m)   # straight at it: 2 px closer, still dead ahead
    assert (b, d) == (0.0, 48.0)
    b, d = goal_after(90.0, 50.0, TURN_RIGHT, m)  # turning towards it: it is now 80 degrees off
    assert d == pytest.approx(math.dist((0, 0), (50 * math.cos(math.radians(80)) - 2, 50 * math.sin(math.radians(80)))))
    assert 80 < b < 83
    assert goal_after(123.0, 45.0, WAIT, m) == (123.0, 45.0)


def test_the_reactive_controller_heads_for_the_goal_and_turns_away_or_waits():
    c = ReactiveController(Motion(1.0, 10.0))
    assert c.decide([], [], 2.0) == KEEP_GOING
    assert c.decide([], [], 90.0) == TURN_RIGHT and c.decide([], [], 270.0) == TURN_LEFT
    assert c.decide([20.0], [25.0], 0.0) == TURN_LEFT     # something ahead on the right: left
    assert c.decide([340.0], [25.0], 0.0) == TURN_RIGHT   # ahead on the left: right
    assert c.decide([90.0], [5.0], 0.0) == KEEP_GOING     # beside it, not ahead: on to the goal
    assert c.decide([5.0, 350.0], [28.0, 10.0], 0.0) == WAIT  # the nearer one ahead is within 12 px
    assert ReactiveController(Motion(1.0, 10.0), wait_enabled=False).decide([5.0], [10.0], 0.0) == TURN_LEFT
