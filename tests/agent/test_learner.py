"""Algorithm 1 (epsilon-greedy, ties keep KeepGoing) and Algorithm 4 (SARSA) with worked numbers."""

import random
import subprocess
import sys

import pytest

from fleet.agent.learner import LEARNERS, SarsaLearner, agent_rng
from fleet.rules.lookahead import Motion
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import LearnerConfig


def learner(**kw):
    return SarsaLearner(LearnerConfig(**kw), Motion(1.0, 10.0), random.Random(0))


def test_algorithm_1_ties_keep_keep_going():
    lr = learner(exploration=0.0)
    assert lr.choose(0) == KEEP_GOING  # all zero: KeepGoing
    lr.q.q[0:4] = [0.0, 1.0, 1.0, 0.0]
    assert lr.choose(0) == TURN_LEFT  # first strictly greatest
    lr.q.q[0:4] = [-5.0, -1.0, -0.5, -3.0]
    assert lr.choose(0) == TURN_RIGHT
    lr.q.q[0:4] = [2.0, 2.0, 2.0, 2.0]
    assert lr.choose(0) == KEEP_GOING


def test_algorithm_1_literal_ties_go_to_turn_left():
    # read literally, Algorithm 1 scans A' in the order section 3.1 lists it (turn left, turn
    # right, wait, keep going) from q = -inf: the first listed action wins every tie
    lr = learner(exploration=0.0, ties="turn-left")
    assert lr.choose(0) == TURN_LEFT  # all zero: TurnLeft
    lr.q.q[0:4] = [1.0, 0.0, 1.0, 1.0]
    assert lr.choose(0) == TURN_RIGHT  # first listed of the tied best
    lr.q.q[0:4] = [1.0, 0.0, 0.0, 1.0]
    assert lr.choose(0) == WAIT
    lr.q.q[0:4] = [3.0, 0.0, 0.0, 1.0]
    assert lr.choose(0) == KEEP_GOING  # a strict best is a strict best
    lr = learner(exploration=0.0, ties="turn-left", wait_enabled=False)
    lr.q.q[0:4] = [1.0, 0.0, 0.0, 1.0]
    assert lr.choose(0) == KEEP_GOING  # Wait is not an action then


def test_algorithm_1_explores_with_probability_r():
    lr = learner(exploration=1.0)
    picks = [lr.choose(0) for _ in range(400)]
    assert set(picks) == {KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT}
    lr = learner(exploration=1.0, wait_enabled=False)
    assert WAIT not in {lr.choose(0) for _ in range(400)}
    lr = learner(exploration=0.25)
    lr.q.q[0:4] = [0.0, 9.0, 0.0, 0.0]
    share = sum(lr.choose(0) != TURN_LEFT for _ in range(4000)) / 4000
    assert 0.14 < share < 0.24  # r * 3/4 of random picks are not the greedy one (0.1875)


def test_algorithm_4_worked_update():
    # Obstacle dead ahead at 15 px: S_t = (a'=0, d'=int(15*19/100)=2) = state 2.
    # A = KeepGoing (all ties), look-ahead d_{t+1} = 14 -> state 2, reward 10 (Alg. 2).
    # Q(2, KG) <- 0 + 1.0 * (10 + 0.8 * Q(2, KG) - 0) = 10, then 10 + (10 + 8 - 10) = 18.
    lr = learner(exploration=0.0)
    d = lr.step([0.0], [15.0])
    assert (d.action, d.state, d.next_state, d.reward) == (KEEP_GOING, 2, 2, 10.0)
    assert lr.q.q[2 * 4 + KEEP_GOING] == 10.0
    lr.step([0.0], [15.0])
    assert lr.q.q[2 * 4 + KEEP_GOING] == pytest.approx(18.0)
    assert lr.q.visits[2] == 2


def test_algorithm_4_alpha_and_gamma():
    lr = learner(exploration=0.0, alpha=0.5, gamma=0.0)
    lr.step([0.0], [15.0])
    assert lr.q.q[8] == 5.0  # 0 + 0.5 * (10 + 0 - 0)
    lr.step([0.0], [15.0])
    assert lr.q.q[8] == pytest.approx(7.5)  # 5 + 0.5 * (10 - 5)


@pytest.mark.parametrize("approach, worse", [("angle-distance", -10.0), ("cardinal", -1.0)])
def test_a_bump_gives_the_last_decision_the_contact_reward(approach, worse):
    # contact block (issue 47): the world cancelled the last move; that update's reward becomes
    # the approach's CONTACT_REWARD, as if the update had used it: Q <- Q + alpha (worse - r)
    lr = learner(exploration=0.0, alpha=0.5, gamma=0.0, approach=approach)
    lr.bumped()  # before any decision: nothing to correct
    assert not any(lr.q.q)
    d = lr.step([180.0], [15.0])  # (behind it: Front empty, cardinal's 5; angle-distance's 16 px: 10)
    assert d.reward > worse
    i = d.state * 4 + d.action
    before = lr.q.q[i]
    lr.bumped()
    assert lr.q.q[i] == pytest.approx(0.5 * worse) and lr.q.q[i] == before + 0.5 * (worse - d.reward)
    lr.bumped()  # once: the reward is already the contact's
    assert lr.q.q[i] == pytest.approx(0.5 * worse)
    near = learner(exploration=0.0, alpha=0.5, gamma=0.0)
    d = near.step([0.0], [5.0])  # a collision predicted: -10 already, a bump changes nothing
    q = near.q.q[:]
    near.bumped()
    assert d.reward == -10.0 and near.q.q == q


def test_a_goal_learner_s_bump_keeps_its_shaping():
    lr = learner(exploration=0.0, alpha=1.0, gamma=0.0, goal=True, shaping=1.0, delivery=0.0)
    d = lr.step([0.0], [50.0], goal=[0.0, 80.0])
    i = d.state * 4 + d.action
    shaping = d.reward - 49.0  # Algorithm 2 of the 49 px predicted (49), plus the shaping
    lr.bumped()
    assert lr.q.q[i] == pytest.approx(-10.0 + shaping)


def test_step_returns_the_action_chosen_on_the_previous_step():
    # A <- A_{t+1} (line 11): what a step returns is the pending A chosen by the step before.
    lr = learner(exploration=0.3)
    rng = random.Random(5)
    for _ in range(200):
        pending = lr.pending
        d = lr.step([rng.uniform(0, 360)], [rng.uniform(0, 99)])
        if pending is not None:
            assert d.action == pending
    assert lr.steps == 200


def test_initial_action_from_first_state():
    lr = learner(exploration=0.0)
    lr.q.q[2 * 4 + TURN_RIGHT] = 50.0  # state 2 prefers TurnRight
    assert lr.step([0.0], [15.0]).action == TURN_RIGHT  # line 2: A selected from S_t


def test_learner_rng_is_derived_from_seed_and_id():
    a = [agent_rng(7, 3).random() for _ in range(3)]
    b = [agent_rng(7, 3).random() for _ in range(3)]
    c = [agent_rng(7, 4).random() for _ in range(3)]
    assert a == b and a != c


@pytest.mark.parametrize(
    "kw",
    [
        {"exploration": -0.1},
        {"exploration": 1.5},
        {"alpha": 2.0},
        {"gamma": float("nan")},
        {"lookahead": "x"},
    ],
    ids=str,
)
def test_bad_learner_config(kw):
    with pytest.raises(ConfigError):
        LearnerConfig(**kw)


def test_agent_package_imports_neither_numpy_nor_typer():
    code = (
        "import sys; import fleet.agent.learner, fleet.agent.qtable, fleet.rules, fleet.agent.node; "
        "bad = [m for m in ('numpy', 'typer', 'dataclasses') if m in sys.modules]; print(bad); "
        "sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def _worked(cls, q1, exploration=0.0, wait=True):
    """One step of ``cls`` with Q(S_t+1, .) = ``q1``; returns Q(S_t, A) after the update."""
    lr = cls(
        LearnerConfig(exploration=exploration, alpha=0.5, gamma=0.8, wait_enabled=wait),
        Motion(1.0, 10.0),
        random.Random(0),
    )
    # d' = 10; one step on, 9
    s, s1, r = lr.encoder.transition([0.0], [52.7], KEEP_GOING, lr.motion)
    lr.pending = KEEP_GOING
    assert s1 != s
    lr.q.q[s1 * 4 : s1 * 4 + 4] = q1
    lr.step([0.0], [52.7])
    return lr.q.q[s * 4 + KEEP_GOING], r


def test_q_learning_moves_towards_the_best_next_value():
    from fleet.agent.learner import QLearner

    got, r = _worked(QLearner, [1.0, 8.0, 2.0, 4.0], exploration=0.5)
    assert got == pytest.approx(0.5 * (r + 0.8 * 8.0))  # max, whatever it does next
    got, r = _worked(QLearner, [1.0, 2.0, 3.0, 9.0], wait=False)
    assert got == pytest.approx(0.5 * (r + 0.8 * 3.0))  # Wait is no action then


def test_expected_sarsa_moves_towards_the_policy_s_expectation():
    from fleet.agent.learner import ExpectedSarsaLearner

    got, r = _worked(ExpectedSarsaLearner, [1.0, 8.0, 2.0, 4.0], exploration=0.2)
    expected = 0.2 * (1 + 8 + 2 + 4) / 4 + 0.8 * 8.0
    assert got == pytest.approx(0.5 * (r + 0.8 * expected))


def test_sarsa_is_unchanged_by_the_interface():
    # the same numbers as before the learner became a plug-in point (test_algorithm_4_*)
    from fleet.agent.learner import SarsaLearner

    got, r = _worked(SarsaLearner, [1.0, 8.0, 2.0, 4.0])
    assert got == pytest.approx(0.5 * (r + 0.8 * 8.0))  # exploration 0: A_t+1 is the greedy one


def test_learners_by_name_and_plug_ins_by_module():
    from fleet.agent.learner import learner_class

    assert set(LEARNERS) == {"sarsa", "q-learning", "expected-sarsa", "reactive"}
    cls = learner_class("tests.agent.plugin:Forgetful")
    assert cls.name == "forgetful"
    for bad in ("nope", "tests.agent.plugin:Missing", "no.such.module:X", "fleet.agent.learner:LEARNERS"):
        with pytest.raises(ConfigError):
            learner_class(bad)


def test_a_subclass_s_own_choose_decides_every_action():
    # the step calls the learner's own ``choose``: a plug-in that replaces it (and not
    # ``step``) still decides every action
    class Cautious(SarsaLearner):
        def choose(self, s: int) -> int:
            return WAIT

    lr = Cautious(LearnerConfig(exploration=0.0), Motion(1.0, 10.0), random.Random(1))
    acts = [lr.step([10.0 * k], [50.0]).action for k in range(5)]
    assert acts == [WAIT] * 5 and lr.pending == WAIT
    plain = SarsaLearner(LearnerConfig(exploration=0.0), Motion(1.0, 10.0), random.Random(1))
    assert [plain.step([10.0 * k], [50.0]).action for k in range(5)] != acts
