"""A learner's configuration: plain data the world hands every learner (stdlib only).

A plain class with slots rather than a dataclass: importing dataclasses (and inspect) costs
the lean agent process about 1.4 MiB.
"""

from __future__ import annotations

import math

from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.errors import ConfigError

#: Algorithm 1's greedy scan order, by ``LearnerConfig.ties`` (docs/paper.md, interpretation 10):
#: "keep-going" scans KeepGoing first, so a tie keeps KeepGoing (the initial A <- keepGoing);
#: "turn-left" scans A' in the order section 3.1 lists it (turn left, turn right, wait, keep
#: going), as the pseudo-code reads literally: q starts at -inf, so the first listed action
#: always replaces keepGoing and a tie goes to TurnLeft.
GREEDY_ORDER = {"keep-going": (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT),
                "turn-left": (TURN_LEFT, TURN_RIGHT, WAIT, KEEP_GOING)}
TIES = tuple(GREEDY_ORDER)


def greedy_order(config: "LearnerConfig") -> tuple[int, ...]:
    """The actions Algorithm 1's greedy loop scans, in order (Wait only when enabled)."""
    return tuple(a for a in GREEDY_ORDER[config.ties] if config.wait_enabled or a != WAIT)


class LearnerConfig:
    """A learner's parameters; defaults are Table 1 (r, alpha, gamma) and the paper's modes.

    A plain class with slots rather than a dataclass (dataclasses costs the lean agent
    process about 1.4 MiB); immutable by convention, validated on construction.
    """

    __slots__ = ("approach", "exploration", "alpha", "gamma", "lookahead", "wait_enabled",
                 "angle_bins", "distance_bins", "ties", "learner")

    def __init__(self, approach: str = "angle-distance", exploration: float = 0.038, alpha: float = 1.0,
                 gamma: float = 0.8, lookahead: str = "paper", wait_enabled: bool = True,
                 angle_bins: int = 25, distance_bins: int = 20, ties: str = "keep-going",
                 learner: str = "sarsa") -> None:
        self.approach = approach          # "angle-distance" or "cardinal"
        self.exploration = exploration    # r of Algorithm 1
        self.alpha = alpha
        self.gamma = gamma
        self.lookahead = lookahead        # the cardinal approach's next-state estimate
        self.wait_enabled = wait_enabled
        self.angle_bins = angle_bins      # H: rows of 15 degrees
        self.distance_bins = distance_bins  # W: columns of 5 px
        self.ties = ties                  # Algorithm 1's greedy order: which of tied actions wins
        self.learner = learner            # sarsa, q-learning, expected-sarsa, or module:Class (a plug-in)
        for name, lo, hi in (("exploration", 0.0, 1.0), ("alpha", 0.0, 1.0), ("gamma", 0.0, 1.0)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or not (lo <= v <= hi):
                raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if lookahead not in ("paper", "geometric"):
            raise ConfigError(f"lookahead must be 'paper' or 'geometric', got {lookahead!r}")
        if not isinstance(learner, str) or not learner or len(learner) > 200:
            raise ConfigError(f"learner must be a name or module:Class, got {learner!r}")
        if ties not in TIES:
            raise ConfigError(f"ties must be one of {', '.join(TIES)}, got {ties!r}")
        if approach not in ("angle-distance", "cardinal"):
            raise ConfigError(f"approach must be one of angle-distance, cardinal, got {approach!r}")

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__slots__}

    def replace(self, **changes) -> "LearnerConfig":
        return LearnerConfig(**{**self.to_dict(), **changes})

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LearnerConfig) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(tuple(self.to_dict().items()))

    def __repr__(self) -> str:
        return "LearnerConfig(" + ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items()) + ")"
