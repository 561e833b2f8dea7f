"""A learner plug-in for the tests (``--learner tests.agent.plugin:Forgetful``): the learner
interface with a target of 0, so that its Q-table stays all zeros and shows it ran."""

from fleet.agent.learner import SarsaLearner


class Forgetful(SarsaLearner):
    name = "forgetful"

    def target(self, r: float, s1: int, a1: int) -> float:
        return 0.0


class Raises(SarsaLearner):
    """Fails at its third step."""

    name = "raises"

    def step(self, *scan):
        if self.steps >= 2:
            raise ValueError("boom")
        return super().step(*scan)


class ReturnsNone(SarsaLearner):
    name = "returns-none"

    def step(self, *scan):
        return None


class HugeState(SarsaLearner):
    name = "huge-state"

    def step(self, *scan):
        return super().step(*scan)._replace(state=2**70)


class Sleeps(SarsaLearner):
    """Hangs in its first step (a plug-in stuck in I/O or a loop)."""

    name = "sleeps"

    def step(self, *scan):
        import time

        time.sleep(3600)
