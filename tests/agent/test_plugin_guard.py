"""A plug-in learner is held to what every learner answers (agent/learner.py's PluginGuard)."""

import pytest

from fleet.agent.learner import PluginGuard, SarsaLearner, build_learner
from fleet.wire.errors import LearnerError
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.world_config import WorldConfig

WORLD = WorldConfig().to_dict()


def _learner(name):
    return build_learner(WORLD, LearnerConfig(learner=f"tests.agent.plugin:{name}"), 3)


def test_built_in_learners_are_not_wrapped_and_plug_ins_are():
    assert type(build_learner(WORLD, LearnerConfig(), 0)) is SarsaLearner
    lr = _learner("Forgetful")
    assert isinstance(lr, PluginGuard)
    d = lr.step([10.0], [50.0])  # a plug-in that keeps the rules runs as itself
    assert d.action in range(4) and lr.steps == 1 and lr.q.n_states == 500


@pytest.mark.parametrize(
    "name,words",
    [
        ("Raises", "failed at step 2: ValueError: boom"),
        ("ReturnsNone", "AttributeError"),
        ("HugeState", "state 1180591620717411303424 is not an index of its table"),
    ],
)
def test_a_plug_in_that_breaks_the_rules_is_one_line_naming_agent_plug_in_and_step(name, words):
    lr = _learner(name)
    with pytest.raises(LearnerError) as e:
        for _ in range(5):
            lr.step([10.0], [50.0])
    msg = str(e.value)
    assert msg.startswith(f"agent 3: the plug-in learner tests.agent.plugin:{name} failed") and words in msg
    assert "\n" not in msg


def test_the_guard_passes_the_table_through_both_ways():
    # load_initial sets learner.q: on the plug-in's own learner, not on the guard
    from fleet.agent.qtable import QTable

    lr = _learner("Forgetful")
    q = QTable(500, [1.0] * 2000, [0] * 500)
    lr.q = q
    assert lr._inner.q is q and lr.q is q


@pytest.mark.parametrize("name", ["Raises", "ReturnsNone", "HugeState"])
def test_a_stepper_steps_a_plug_in_through_its_guard(name):
    # ScalarStepper caches each learner's fast step: a guard must hand out its own, not its plug-in's
    from fleet.agent.carry import ScalarStepper

    stepper = ScalarStepper({3: _learner(name)})
    with pytest.raises(LearnerError, match=f"agent 3: the plug-in learner tests.agent.plugin:{name} failed"):
        for _ in range(5):
            stepper.step([3], [1], [10.0], [50.0])
