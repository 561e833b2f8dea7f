"""A learner plug-in for the tests (``--learner tests.agent.plugin:Forgetful``): the learner
interface with a target of 0, so that its Q-table stays all zeros and shows it ran."""

from fleet.agent.learner import SarsaLearner


class Forgetful(SarsaLearner):
    name = "forgetful"

    def target(self, r: float, s1: int, a1: int) -> float:
        return 0.0
