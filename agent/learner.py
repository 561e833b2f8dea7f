"""Tabular SARSA as in the paper's Algorithm 4, with Algorithm 1's exploration.

The learner sees only its own scan (bearings and distances in its own frame) and its own
speed and turn step; it never sees the world. One ``step`` is one pass of Algorithm 4's
loop. It returns the action A whose consequence the look-ahead just evaluated; the world
applies that action (rotation, then translation unless Wait) before the next scan.
"""

from __future__ import annotations

import math
import random
from collections import namedtuple

from agent.encoders import Motion, make_encoder
from agent.qtable import QTable
from world.errors import ConfigError
from world.protocol import ACTIONS, KEEP_GOING, N_ACTIONS, TURN_LEFT, TURN_RIGHT, WAIT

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
                 "angle_bins", "distance_bins", "ties")

    def __init__(self, approach: str = "angle-distance", exploration: float = 0.038, alpha: float = 1.0,
                 gamma: float = 0.8, lookahead: str = "paper", wait_enabled: bool = True,
                 angle_bins: int = 25, distance_bins: int = 20, ties: str = "keep-going") -> None:
        self.approach = approach          # "angle-distance" or "cardinal"
        self.exploration = exploration    # r of Algorithm 1
        self.alpha = alpha
        self.gamma = gamma
        self.lookahead = lookahead        # the cardinal approach's next-state estimate
        self.wait_enabled = wait_enabled
        self.angle_bins = angle_bins      # H: rows of 15 degrees
        self.distance_bins = distance_bins  # W: columns of 5 px
        self.ties = ties                  # Algorithm 1's greedy order: which of tied actions wins
        for name, lo, hi in (("exploration", 0.0, 1.0), ("alpha", 0.0, 1.0), ("gamma", 0.0, 1.0)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or not (lo <= v <= hi):
                raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if lookahead not in ("paper", "geometric"):
            raise ConfigError(f"lookahead must be 'paper' or 'geometric', got {lookahead!r}")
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


def agent_rng(seed: int, agent_id: int) -> random.Random:
    """The learner's own generator, derived from the root seed and its id (stdlib only)."""
    return random.Random(f"fleet:{seed}:agent:{agent_id}")


#: One step's outcome: the action for the world, and the reward and states for the monitor.
Decision = namedtuple("Decision", ["action", "reward", "state", "next_state"])


class SarsaLearner:
    """One agent's learner. ``step(bearings, distances)`` is one iteration of Algorithm 4."""

    def __init__(self, config: LearnerConfig, motion: Motion, rng: random.Random,
                 sensor_range: float = 100.0, qtable: QTable | None = None) -> None:
        self.config = config
        self.motion = motion
        self.rng = rng
        self.encoder = make_encoder(config.approach, sensor_range, config.lookahead,
                                             config.angle_bins, config.distance_bins)
        self.q = qtable if qtable is not None else QTable(self.encoder.n_states)
        if self.q.n_states != self.encoder.n_states:
            raise ConfigError(f"Q-table has {self.q.n_states} states, the {config.approach} encoder {self.encoder.n_states}")
        self.actions = ACTIONS if config.wait_enabled else tuple(a for a in ACTIONS if a != WAIT)
        self.greedy = greedy_order(config)  # the scan order of Algorithm 1's lines 7-11
        self.pending: int | None = None  # A: chosen last step, evaluated and applied this step
        self.steps = 0

    def choose(self, s: int) -> int:
        """Algorithm 1: explore with probability r, else the greedy action (ties: ``config.ties``)."""
        if self.rng.random() < self.config.exploration:      # 1-4
            return self.rng.choice(self.actions)
        q = -math.inf                                           # 5
        best = KEEP_GOING                                       # 6
        base = s * N_ACTIONS
        table = self.q.q
        for a in self.greedy:                                   # 7: in ``greedy_order``
            v = table[base + a]
            if v > q:                                           # 8: strictly greater
                best, q = a, v                                  # 9
        return best                                             # 12

    def step(self, bearings: list[float], distances: list[float]) -> Decision:
        enc, q = self.encoder, self.q.q
        obs = enc.observe(bearings, distances)          # 4: sensor readings d_t, a_t
        s = enc.state(obs)                              # 5: S_t by (1), (2)
        if self.pending is None:                        # 2: select initial action A
            self.pending = self.choose(s)
        a = self.pending
        nxt = enc.lookahead(obs, a, self.motion)        # 6-7: rotate V by A, (3), (4)
        s1 = enc.state(nxt)
        a1 = self.choose(s1)                            # 8: A_{t+1} by Algorithm 1
        r = enc.reward(nxt)                             # 9: Algorithm 2 or 3
        i = s * N_ACTIONS + a
        alpha, gamma = self.config.alpha, self.config.gamma
        q[i] = q[i] + alpha * (r + gamma * q[s1 * N_ACTIONS + a1] - q[i])  # 10
        self.pending = a1                               # 11: A <- A_{t+1}
        self.q.visits[s] += 1
        self.steps += 1
        return Decision(a, r, s, s1)                    # 12-13: the world applies A
