"""The video's frames between snapshots (run/replay.py's ``between``) and its time stamp."""

import numpy as np

from fleet.run.replay import between
from fleet.world.render import BACKGROUND, draw_lines, draw_text


def _snap(xy, heading, ids=(0, 1)):
    return {
        "agents": {
            "id": list(ids),
            "xy": [list(p) for p in xy],
            "heading": list(heading),
            "colour": ["#112233"] * len(ids),
        }
    }


def test_agents_move_part_of_the_way_to_the_next_snapshot_and_turn_the_short_way():
    a = _snap([(10.0, 10.0), (100.0, 100.0)], [350.0, 90.0])
    b = _snap([(22.0, 10.0), (100.0, 112.0)], [10.0, 80.0])
    mid = between(a, b, 0.5)
    assert mid["xy"] == [[16.0, 10.0], [100.0, 106.0]]
    assert mid["heading"] == [360.0, 85.0]  # 350 -> 10 through 0, not through 180
    assert between(a, b, 0.0) is a["agents"] and between(a, None, 0.5) is a["agents"]


def test_a_respawn_or_an_agent_gone_is_not_interpolated():
    a = _snap([(10.0, 10.0), (100.0, 100.0)], [0.0, 0.0])
    b = _snap([(500.0, 400.0)], [0.0], ids=(0,))  # agent 0 respawned far away, agent 1 gone
    mid = between(a, b, 0.5)
    assert mid["xy"] == [[10.0, 10.0], [100.0, 100.0]]


def test_lines_are_drawn_all_at_once_end_to_end_and_clipped():
    img = np.full((20, 20, 3), 255, np.uint8)
    draw_lines(
        img,
        np.array([[0.0, 0.0], [5.0, 15.0], [-10.0, 5.0]]),
        np.array([[9.0, 0.0], [5.0, 15.0], [30.0, 5.0]]),
        np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]], np.uint8),
    )
    assert (img[0, 0:10] == [1, 2, 3]).all() and (img[15, 5] == [4, 5, 6]).all()  # a point is a segment
    assert (img[5, :] == [7, 8, 9]).all()  # clipped at the sides


def test_the_time_stamp_is_drawn_on_a_white_box():
    img = np.zeros((30, 120, 3), np.uint8)
    draw_text(img, "t=12.50s", 4, 4, px=2)
    box = img[2:16, 2:70]
    assert (box == 0).all(axis=2).sum() > 40 and (box == BACKGROUND).all(axis=2).sum() > 300


def test_stations_are_drawn_in_their_role_s_colour_where_the_scenario_puts_them():
    from fleet.world.render import DROPOFF, PICKUP, draw_stations

    img = np.full((100, 200, 3), 255, np.uint8)
    draw_stations(
        img, {"stations": {"xy": [[30, 30], [150, 60]], "r": [10, 12], "role": ["pickup", "dropoff"]}}
    )
    assert tuple(img[20, 30]) == PICKUP and tuple(img[60, 138]) == DROPOFF  # their edges
    assert img[30, 30, 1] > img[30, 30, 0] and tuple(img[90, 100]) == (
        255,
        255,
        255,
    )  # tinted inside, nothing else


def test_the_heatmap_counts_collisions_and_waits_where_they_happen_and_tints_those_cells():
    from fleet.world.render import HEAT_CELL, Heat

    heat = Heat((100, 60))
    agents = {
        "xy": [[5, 5], [5, 6], [45, 25], [95, 55], [-3, 5]],
        "colliding": [True, True, False, False, True],
        "waiting": [False, False, True, False, True],
    }
    heat.count(agents)
    heat.count(agents)
    assert heat.collide[0, 0] == 4 and heat.wait[25 // HEAT_CELL, 45 // HEAT_CELL] == 2
    assert heat.collide.sum() == 4 and heat.wait.sum() == 2  # the one outside the world is not counted
    img = np.full((60, 100, 3), 255, np.uint8)
    heat.draw(img)
    assert (
        img[5, 5, 0] > img[5, 5, 2] and img[25, 45, 2] > img[25, 45, 0]
    )  # red where they collided, blue waits
    assert tuple(img[50, 10]) == (255, 255, 255)


def test_stuck_and_deadlocked_carts_are_outlined_and_the_overlay_writes_the_jams():
    from fleet.world.render import DEADLOCKED, STUCK, draw_agents

    img = np.full((60, 120, 3), 255, np.uint8)
    agents = {
        "id": [0, 1, 2],
        "xy": [[20.0, 30.0], [60.0, 30.0], [100.0, 30.0]],
        "heading": [0.0, 0.0, 0.0],
        "colour": ["#112233"] * 3,
        "colliding": [False, False, False],
        "jam": [0, 1, 2],
    }
    draw_agents(img, agents)
    ring = lambda x: img[30, x - 8]  # noqa: E731 (a pixel of the ring left of a cart's square)
    assert (ring(20) == BACKGROUND).all() and tuple(ring(60)) == STUCK and tuple(ring(100)) == DEADLOCKED
    text = np.zeros((20, 200, 3), np.uint8)
    draw_text(text, "blk 12 stk 3s dl 1", 2, 2, px=1)  # every glyph the overlay's line needs
    assert (text == 0).all(axis=2).sum() > 20
