"""A cart's side of the contract net (fleet.agent.calls): it keeps each station's latest call
and, idle, answers the nearest one of its scan's tick."""

from fleet.agent.calls import MOST_STATIONS, CallBoard


def call(t, s, bag, x, y):
    return {"t": t, "s": s, "bag": bag, "x": x, "y": y}


def test_an_idle_cart_answers_the_nearest_call_of_its_tick_and_a_busy_one_does_not():
    board = CallBoard()
    assert board.hear(call(5, 0, 11, 0.0, 0.0)) and board.hear(call(5, 3, 12, 30.0, 40.0))
    assert board.hear(call(4, 1, 13, 29.0, 40.0))  # an older tick's: not answered at tick 5
    assert board.answer(0, [27.0, 36.0, 0.0], 5) == {"bid": [3, 12, 25.0]}
    assert board.answer(0, [1.0, 0.0, 0.0], 5) == {"bid": [0, 11, 1.0]}
    assert board.answer(1, [1.0, 0.0, 0.0], 5) is None  # on its way to a bag
    assert board.answer(0, None, 5) is None  # no pose: nothing to answer from
    assert board.answer(0, [1.0, 0.0, 0.0], 6) is None  # no call of tick 6
    board.hear(call(6, 0, 11, 0.0, 0.0))  # a station's new call replaces its old
    assert board.answer(0, [30.0, 40.0, 0.0], 5) == {"bid": [3, 12, 0.0]}
    assert board.answer(0, [30.0, 40.0, 0.0], 6) == {"bid": [0, 11, 2500.0]}


def test_calls_from_more_stations_than_a_scenario_has_are_refused():
    board = CallBoard()
    assert all(board.hear(call(1, s, s, 0.0, 0.0)) for s in range(MOST_STATIONS))
    assert not board.hear(call(1, MOST_STATIONS, 0, 0.0, 0.0))
    assert board.hear(call(2, 0, 7, 0.0, 0.0))  # a known station's next call still
    assert len(board.calls) == MOST_STATIONS


def test_a_learner_host_answers_for_each_of_its_idle_carts_as_each_would_alone():
    board = CallBoard()
    board.hear(call(5, 0, 11, 0.0, 0.0))
    board.hear(call(5, 3, 12, 30.0, 40.0))
    ids, jobs = [7, 8, 9, 10], [0, 2, 0, 0]
    poses = [[27.0, 36.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], None]
    want = [
        [aid, *board.answer(j, p, 5)["bid"]] for aid, j, p in zip(ids, jobs, poses) if board.answer(j, p, 5)
    ]
    assert board.answers(ids, jobs, poses, 5) == want == [[7, 3, 12, 25.0], [9, 0, 11, 1.0]]
    assert board.answers(ids, jobs, poses, 6) == []  # no call of tick 6
