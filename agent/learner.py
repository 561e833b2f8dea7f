"""The learners fleet ships and how a runner builds one: the registry behind ``--learner``.

Every learner is a ``fleet.agent.protocol.Learner``: the tabular ones (``fleet.agent.sarsa``:
SARSA as in Algorithm 4, Q-learning, Expected SARSA, goal-directed or not), the reactive baseline
(``fleet.agent.reactive``), and plug-ins (``--learner module:Class``), which ``build_learner``
hands out held by a ``PluginGuard``. ``load_initial`` and ``check_initial_tables`` start learners
from Q-table files.
"""

from __future__ import annotations

import math

from fleet.agent.protocol import Decision, agent_rng
from fleet.agent.qtable import QTable
from fleet.agent.reactive import ReactiveLearner
from fleet.agent.sarsa import ExpectedSarsaLearner, QLearner, SarsaLearner
from fleet.rules.lookahead import Motion
from fleet.wire.actions import ACTIONS
from fleet.wire.errors import ConfigError, LearnerError
from fleet.wire.learner_config import LearnerConfig, n_states_of
from fleet.wire.messages import MAX_REWARD

# (SarsaLearner and its kin re-exported: 0.2's plug-ins import them from here)
__all__ = [
    "GOAL_LEARNERS",
    "LEARNERS",
    "ExpectedSarsaLearner",
    "PluginGuard",
    "QLearner",
    "SarsaLearner",
    "build_learner",
    "check_initial_tables",
    "learner_class",
    "load_initial",
]

#: The learners fleet ships, by the name ``--learner`` takes.
LEARNERS = {c.name: c for c in (SarsaLearner, QLearner, ExpectedSarsaLearner, ReactiveLearner)}
#: Those that read the goal reading (a scenario's carts), whatever ``goal`` says.
GOAL_LEARNERS = ("reactive",)


def learner_class(name: str):
    """The learner class ``name`` names: a built-in (``sarsa``, ``q-learning``,
    ``expected-sarsa``) or ``module:Class`` (a plug-in, imported here); ConfigError if not."""
    if name in LEARNERS:
        return LEARNERS[name]
    module, sep, cls = name.partition(":")
    dotted = all(part.isidentifier() for part in module.split("."))
    if not sep or not module or not cls or not dotted or not cls.isidentifier():
        raise ConfigError(
            f"learner must be one of {', '.join(LEARNERS)} or module:Class (a dotted module name and "
            f"a class name), got {name!r}"
        )
    import importlib  # lazy: kept off the lean agent process

    try:
        found = getattr(importlib.import_module(module), cls)
    except Exception as e:  # a plug-in's import may raise anything: one line, not a traceback
        raise ConfigError(f"cannot load learner {name!r}: {type(e).__name__}: {e}") from None
    if not callable(getattr(found, "step", None)):
        raise ConfigError(f"learner {name!r} has no step method")
    return found


def build_learner(world: dict, config: LearnerConfig, agent_id: int):
    """The learner of agent ``agent_id`` in a world of configuration ``world`` (the world's
    ``config`` reply, or ``WorldConfig.to_dict()``): its body's motion and sensor range, and
    its own generator from the root seed. Every runner makes its learners here; a plug-in
    comes held by a PluginGuard."""
    cls = learner_class(config.learner)
    learner = cls(
        config,
        Motion(float(world["speed"]), float(world["turn_deg"])),
        agent_rng(int(world["seed"]), agent_id),
        float(world["sensor_range"]),
    )
    return learner if cls in LEARNERS.values() else PluginGuard(learner, config.learner, agent_id)


class PluginGuard:
    """A plug-in learner held to what every learner answers: its ``step`` must return a
    Decision whose action is one of the four, whose reward is finite within MAX_REWARD and
    whose state is an index of its table. Anything else, or an exception, is a LearnerError
    of one line naming the agent, the plug-in and the step (its process stops with it, instead
    of a traceback a decision). The rest of the learner (its table, steps, generator) is the
    plug-in's own."""

    def __init__(self, inner, name: str, agent_id: int) -> None:
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_aid", agent_id)

    def step(self, bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) -> Decision:
        inner = self._inner
        try:
            dec = inner.step(bearings, distances, n_obstacles, goal, predicted, job)
            a, r, s = dec.action, dec.reward, dec.state
        except Exception as e:  # a plug-in may raise anything: one line, not a traceback
            raise self._failed(f"{type(e).__name__}: {e}") from None
        q = getattr(inner, "q", None)
        most = q.n_states if q is not None and hasattr(q, "n_states") else 1 << 31
        if not (type(a) is int and a in ACTIONS):
            raise self._failed(f"action {a!r} is not one of {list(ACTIONS)}")
        if not (isinstance(r, (int, float)) and math.isfinite(r) and -MAX_REWARD <= r <= MAX_REWARD):
            raise self._failed(f"reward {r!r} is not a finite number within {MAX_REWARD:g}")
        if not (type(s) is int and 0 <= s < most):
            raise self._failed(f"state {s!r} is not an index of its table (0 to {most - 1})")
        return dec

    def bumped(self) -> None:
        """The plug-in's ``bumped`` (``fleet.agent.protocol``) if it has one; a failure is a
        LearnerError as a step's is."""
        inner = getattr(self._inner, "bumped", None)
        if inner is None:
            return
        try:
            inner()
        except Exception as e:  # a plug-in may raise anything: one line, not a traceback
            raise self._failed(f"bumped: {type(e).__name__}: {e}") from None

    def _failed(self, what: str) -> LearnerError:
        steps = getattr(self._inner, "steps", "?")
        return LearnerError(
            f"agent {self._aid}: the plug-in learner {self._name} failed at step {steps}: {what[:200]}"
        )

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def __setattr__(self, name, value) -> None:
        setattr(self._inner, name, value)


def load_initial(learner, path) -> dict | None:
    """Start ``learner`` from the Q-table file ``path`` if there is one; returns the file's meta
    (None: no file). QTableError if the file is corrupt or does not fit the learner."""
    from pathlib import Path  # lazy: kept off the lean agent process

    if path is None or not (Path(path).exists() or Path(path).is_symlink()):
        return None  # (a dangling link is not "no table": QTable.load says what it is)
    # (a goal-directed learner's table is the encoder's states times the goal's sectors)
    n = learner.q.n_states if isinstance(getattr(learner, "q", None), QTable) else learner.encoder.n_states
    learner.q, meta = QTable.load(path, learner.config.approach, n)
    return meta


def check_initial_tables(directory, config: LearnerConfig, ids, sensor_range: float = 100.0) -> int:
    """Read every ``agent-<id>.qtable`` of ``directory`` the run would start from, before any
    process starts: QTableError names the first that is corrupt or does not fit. Returns how
    many there are."""
    from pathlib import Path  # lazy: kept off the lean agent process

    n_states = n_states_of(config.to_dict())
    found = 0
    for aid in ids:
        path = Path(directory) / f"agent-{aid}.qtable"
        if path.exists() or path.is_symlink():
            QTable.load(path, config.approach, n_states)
            found += 1
    return found
