"""A learner's configuration: plain data the world hands every learner (stdlib only).

A plain class with slots rather than a dataclass: importing dataclasses (and inspect) costs
the lean agent process about 1.4 MiB.
"""

from __future__ import annotations

import math

from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT
from fleet.wire.errors import ConfigError

__all__ = [
    "APPROACHES",
    "DEFAULTS",
    "FEW_MAX",
    "GOAL_SECTORS",
    "GREEDY_ORDER",
    "LEVELS",
    "LearnerConfig",
    "MAX_PARTITIONS",
    "MEDIATIONS",
    "PRIORITIES",
    "TIES",
    "YIELDS",
    "cardinal_values",
    "greedy_order",
    "n_states_of",
    "reads_goal",
]

#: Algorithm 1's greedy scan order, by ``LearnerConfig.ties`` (docs/paper.md, interpretation 10):
#: "keep-going" scans KeepGoing first, so a tie keeps KeepGoing (the initial A <- keepGoing);
#: "turn-left" scans A' in the order section 3.1 lists it (turn left, turn right, wait, keep
#: going), as the pseudo-code reads literally: q starts at -inf, so the first listed action
#: always replaces keepGoing and a tie goes to TurnLeft.
GREEDY_ORDER = {
    "keep-going": (KEEP_GOING, TURN_LEFT, TURN_RIGHT, WAIT),
    "turn-left": (TURN_LEFT, TURN_RIGHT, WAIT, KEEP_GOING),
}
TIES = tuple(GREEDY_ORDER)

#: The cardinal approach's finer partitions (the paper's section 5.1): levels per partition,
#: 2 (presence: the paper's 16 states with 4 partitions) or 3 (none / a few / many: 81).
LEVELS = (2, 3)
#: "A few" objects in a partition is 1..FEW_MAX, "many" more (docs/paper.md, interpretation 21:
#: the closest to an even split of the non-empty partitions of a random fleet's scans in the
#: default world: 1-2 objects 43%, 3 or more 57%).
FEW_MAX = 2
MAX_PARTITIONS = 16
#: The paper's two state discretisations (section 3.1), by the name every surface takes.
APPROACHES = ("angle-distance", "cardinal")
#: Every learner parameter's default, in one place: Table 1 (r, alpha, gamma) and the paper's
#: modes. LearnerConfig's constructor and the command line's options read them here.
DEFAULTS = {
    "approach": "angle-distance",
    "exploration": 0.038,
    "alpha": 1.0,
    "gamma": 0.8,
    "lookahead": "paper",
    "wait_enabled": True,
    "angle_bins": 25,
    "distance_bins": 20,
    "ties": "keep-going",
    "learner": "sarsa",
    "partitions": 4,
    "levels": 2,
    "few_max": FEW_MAX,
    "second_sensor": False,
    "negotiate": False,
    "claim_radius": 20.0,
    "cell_size": 100.0,
    "mediated": False,
    "yield_by": "wait",
    "priority": "id",
    "rotate_ticks": 125,
    "mediation": "wait",
    "goal": False,
    "shaping": 1.0,
    "intents_ahead": False,
    "delivery": 0.0,
}
#: A goal-directed learner's goal sectors (fleet.agent.goals reads it here): its states are the
#: approach's times these.
GOAL_SECTORS = 8
#: How a negotiating agent gives way (agent/negotiation.py): it waits (the paper's Wait; a turn
#: to the right with Wait disabled), or it turns away from the neighbour's path and keeps moving.
YIELDS = ("wait", "turn")
#: Who gives way to whom: the lower id always, or a rank drawn afresh every ``rotate_ticks``
#: ticks from (id, period), so that no agent gives way forever.
PRIORITIES = ("id", "rotating")
#: What a mediator does in a jam (fleet.mediator): one agent goes and the others wait, or it
#: steers every agent of the jam toward free space (the agents turn toward their headings).
MEDIATIONS = ("wait", "steer")
#: The most states of a Q-table (wire/messages.py's MAX_STATES, repeated: this module stands alone).
_MAX_STATES = 65_536


def cardinal_values(levels: int, second_sensor: bool) -> int:
    """The values one cardinal partition takes: its level (0 = none, 1..levels-1), and with the
    second sensor, for each level above none, whether an agent is among its objects."""
    return levels if not second_sensor else 1 + 2 * (levels - 1)


def n_states_of(learner: dict) -> int:
    """The states of a learner of configuration ``learner`` (``LearnerConfig.to_dict()``, or the
    ``learner`` part of a world's config; older ones lack the newer fields: their defaults)."""
    goal = GOAL_SECTORS if learner.get("goal") else 1
    if learner.get("approach") == "cardinal":
        values = cardinal_values(int(learner.get("levels", 2)), bool(learner.get("second_sensor", False)))
        return values ** int(learner.get("partitions", 4)) * goal
    return int(learner.get("angle_bins", 25)) * int(learner.get("distance_bins", 20)) * goal


def reads_goal(config) -> bool:
    """Whether learners of ``config`` read each scan's goal reading (a scenario's carts): the
    goal-directed ones and the reactive baseline."""
    return bool(config.goal) or config.learner == "reactive"


def greedy_order(config: "LearnerConfig") -> tuple[int, ...]:
    """The actions Algorithm 1's greedy loop scans, in order (Wait only when enabled)."""
    return tuple(a for a in GREEDY_ORDER[config.ties] if config.wait_enabled or a != WAIT)


class LearnerConfig:
    """A learner's parameters; defaults are Table 1 (r, alpha, gamma) and the paper's modes.

    A plain class with slots rather than a dataclass (dataclasses costs the lean agent
    process about 1.4 MiB); immutable by convention, validated on construction.
    """

    __slots__ = (
        "approach",
        "exploration",
        "alpha",
        "gamma",
        "lookahead",
        "wait_enabled",
        "angle_bins",
        "distance_bins",
        "ties",
        "learner",
        "partitions",
        "levels",
        "few_max",
        "second_sensor",
        "negotiate",
        "claim_radius",
        "cell_size",
        "mediated",
        "yield_by",
        "priority",
        "rotate_ticks",
        "mediation",
        "goal",
        "shaping",
        "intents_ahead",
        "delivery",
    )

    def __init__(
        self,
        approach: str = DEFAULTS["approach"],
        exploration: float = DEFAULTS["exploration"],
        alpha: float = DEFAULTS["alpha"],
        gamma: float = DEFAULTS["gamma"],
        lookahead: str = DEFAULTS["lookahead"],
        wait_enabled: bool = DEFAULTS["wait_enabled"],
        angle_bins: int = DEFAULTS["angle_bins"],
        distance_bins: int = DEFAULTS["distance_bins"],
        ties: str = DEFAULTS["ties"],
        learner: str = DEFAULTS["learner"],
        partitions: int = DEFAULTS["partitions"],
        levels: int = DEFAULTS["levels"],
        few_max: int = DEFAULTS["few_max"],
        second_sensor: bool = DEFAULTS["second_sensor"],
        negotiate: bool = DEFAULTS["negotiate"],
        claim_radius: float = DEFAULTS["claim_radius"],
        cell_size: float = DEFAULTS["cell_size"],
        mediated: bool = DEFAULTS["mediated"],
        yield_by: str = DEFAULTS["yield_by"],
        priority: str = DEFAULTS["priority"],
        rotate_ticks: int = DEFAULTS["rotate_ticks"],
        mediation: str = DEFAULTS["mediation"],
        goal: bool = DEFAULTS["goal"],
        shaping: float = DEFAULTS["shaping"],
        intents_ahead: bool = DEFAULTS["intents_ahead"],
        delivery: float = DEFAULTS["delivery"],
    ) -> None:
        self.approach = approach  # "angle-distance" or "cardinal"
        self.exploration = exploration  # r of Algorithm 1
        self.alpha = alpha
        self.gamma = gamma
        self.lookahead = lookahead  # the cardinal approach's next-state estimate
        self.wait_enabled = wait_enabled
        self.angle_bins = angle_bins  # H: rows of 15 degrees
        self.distance_bins = distance_bins  # W: columns of 5 px
        self.ties = ties  # Algorithm 1's greedy order: which of tied actions wins
        self.learner = learner  # sarsa, q-learning, expected-sarsa, or module:Class (a plug-in)
        self.partitions = partitions  # cardinal: sectors around the agent (the paper's 4)
        self.levels = levels  # cardinal: 2 presence (the paper's), 3 none / a few / many
        self.few_max = few_max  # cardinal, 3 levels: "a few" is 1..few_max objects
        self.second_sensor = second_sensor  # cardinal: each partition tells agents from obstacles
        self.negotiate = negotiate  # agent-to-agent negotiation (agent/negotiation.py)
        self.claim_radius = claim_radius  # negotiation: px within which a claim gives way
        self.cell_size = cell_size  # negotiation: the side of a spatial cell, px
        self.mediated = mediated  # agents listen to a mediator's advice (fleet.mediator)
        self.yield_by = yield_by  # negotiation: give way by waiting or by turning away
        self.priority = priority  # negotiation: the lower id, or a rank that rotates
        self.rotate_ticks = rotate_ticks  # negotiation, rotating priority: ticks between new ranks
        self.mediation = mediation  # mediated: the mediator makes a jam wait, or steers it
        self.goal = goal  # goal-directed (a scenario's carts): states x goal sectors
        self.shaping = shaping  # goal-directed: the weight of the potential-based shaping
        self.intents_ahead = intents_ahead  # negotiation: neighbours' intents as predicted obstacles
        self.delivery = delivery  # goal-directed: the reward of delivering a bag (0: none)
        for name, lo, hi in (("exploration", 0.0, 1.0), ("alpha", 0.0, 1.0), ("gamma", 0.0, 1.0)):
            v = getattr(self, name)
            if (
                not isinstance(v, (int, float))
                or isinstance(v, bool)
                or not math.isfinite(v)
                or not (lo <= v <= hi)
            ):
                raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if lookahead not in ("paper", "geometric"):
            raise ConfigError(f"lookahead must be 'paper' or 'geometric', got {lookahead!r}")
        if not isinstance(learner, str) or not learner or len(learner) > 200:
            raise ConfigError(f"learner must be a name or module:Class, got {learner!r}")
        if ties not in TIES:
            raise ConfigError(f"ties must be one of {', '.join(TIES)}, got {ties!r}")
        if approach not in ("angle-distance", "cardinal"):
            raise ConfigError(f"approach must be one of angle-distance, cardinal, got {approach!r}")
        for name, lo, hi in (("partitions", 2, MAX_PARTITIONS), ("few_max", 1, 1_000)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise ConfigError(f"{name} must be an integer in {lo}-{hi}, got {v!r}")
        if levels not in LEVELS or isinstance(levels, bool):
            raise ConfigError(f"levels must be 2 (presence) or 3 (none, a few, many), got {levels!r}")
        for name in ("second_sensor", "negotiate", "mediated", "goal", "intents_ahead"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name, lo, hi in (("claim_radius", 0.0, 1000.0), ("cell_size", 1.0, 100_000.0)):
            v = getattr(self, name)
            if (
                not isinstance(v, (int, float))
                or isinstance(v, bool)
                or not math.isfinite(v)
                or not lo < v <= hi
            ):
                raise ConfigError(f"{name} must be a number in ({lo:g}, {hi:g}] px, got {v!r}")
        if yield_by not in YIELDS:
            raise ConfigError(f"yield_by must be one of {', '.join(YIELDS)}, got {yield_by!r}")
        if priority not in PRIORITIES:
            raise ConfigError(f"priority must be one of {', '.join(PRIORITIES)}, got {priority!r}")
        if (
            not isinstance(rotate_ticks, int)
            or isinstance(rotate_ticks, bool)
            or not 1 <= rotate_ticks <= 1_000_000
        ):
            raise ConfigError(f"rotate_ticks must be an integer in 1-1000000, got {rotate_ticks!r}")
        if (
            not isinstance(shaping, (int, float))
            or isinstance(shaping, bool)
            or not math.isfinite(shaping)
            or not 0.0 <= shaping <= 1000.0
        ):
            raise ConfigError(f"shaping must be a number in [0, 1000], got {shaping!r}")
        if (
            not isinstance(delivery, (int, float))
            or isinstance(delivery, bool)
            or not math.isfinite(delivery)
            or not 0.0 <= delivery <= 1e6
        ):
            raise ConfigError(f"delivery must be a number in [0, 1e6], got {delivery!r}")
        if mediation not in MEDIATIONS:
            raise ConfigError(f"mediation must be one of {', '.join(MEDIATIONS)}, got {mediation!r}")
        if intents_ahead and not negotiate:
            raise ConfigError("intents_ahead reads negotiation's intents: give --negotiate")
        if mediation != "wait" and not mediated:
            raise ConfigError(f"mediation {mediation} is the mediator's: give --mediator")
        if approach != "cardinal" and (partitions != 4 or levels != 2 or second_sensor):
            raise ConfigError(
                "partitions, levels and the second sensor are the cardinal approach's: "
                "give --approach cardinal"
            )
        if n_states_of(self.to_dict()) > _MAX_STATES:
            if cardinal_values(levels, second_sensor) ** partitions > _MAX_STATES:
                raise ConfigError(
                    f"{partitions} partitions of {cardinal_values(levels, second_sensor)} values are "
                    f"{cardinal_values(levels, second_sensor) ** partitions} states, more than a Q-table "
                    f"holds ({_MAX_STATES}): fewer partitions or levels"
                )
            raise ConfigError(
                f"{n_states_of(self.to_dict())} states with the goal's {GOAL_SECTORS} sectors, more "
                f"than a Q-table holds ({_MAX_STATES}): fewer partitions or levels"
            )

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
