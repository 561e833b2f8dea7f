"""State encoders of the paper's two approaches, with their look-ahead and reward.

An encoder turns a scan (bearings clockwise from the heading, in degrees, and distances in
pixels, both in the agent's own frame) into an observation, an observation into a state
index, and predicts the observation after an action (the look-ahead of section 3.2).
Pure Python: this runs on the agent's onboard computer.
"""

from __future__ import annotations

import math
from collections import namedtuple

from fleet.wire.actions import WAIT, turn_sign
from fleet.wire.arith import atan2_deg, cos_sin_deg
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import APPROACHES

# Plain namedtuples and classes, not dataclasses: importing dataclasses (and inspect) costs
# the onboard process memory (docs/performance.md).

#: What a learner knows about its own body: speed (px per tick) and turn step (degrees).
Motion = namedtuple("Motion", ["speed", "turn_deg"], defaults=[1.0, 10.0])

# An encoder has ``name``, ``n_states`` and four methods: ``observe(bearings, distances)``,
# ``state(obs) -> int``, ``lookahead(obs, action, motion) -> obs`` and ``reward(obs) -> float``.


def _step(action: int, motion: Motion) -> tuple[float, float]:
    """The agent's move for an action: (its turn in degrees, clockwise; the step it then
    takes along its new heading, 0 for Wait)."""
    return turn_sign(action) * motion.turn_deg, (0.0 if action == WAIT else motion.speed)


def _relative(b_deg: float, d: float, turn: float, v: float) -> tuple[float, float]:
    """Bearing and distance of a point seen at (b, d) after turning by ``turn`` degrees and
    stepping ``v`` px along the new heading: formulas (3) and (4), written in the frame of
    the new V (x along it), where the point lies at d (cos, sin)(b - turn) and the agent at
    (v, 0). Portable arithmetic only (fleet.wire.arith): the batch learners compute the same
    with numpy, bit for bit."""
    c, s = cos_sin_deg(b_deg - turn)
    ox = d * c - v  # D_{t+1} = O - (x, y)_{t+1}          (3)
    oy = d * s
    d1 = math.sqrt(ox * ox + oy * oy)  # d_{t+1} = sqrt(x_D^2 + y_D^2)     (4)
    if ox == 0.0 and oy == 0.0:
        return 0.0, d1  # on the point itself: bearing 0
    a1 = atan2_deg(oy, ox)  # a_{t+1}: the angle from the new V, clockwise
    if a1 < 0.0:
        a1 += 360.0
    if a1 >= 360.0:
        a1 = 0.0
    return a1, d1


# --------------------------------------------------------------------------- approach 1
#: The angle-distance observation: the nearest object (angle in degrees clockwise from the
#: heading, distance in px), or ``seen=False`` with distance = the sensor range.
Nearest = namedtuple("Nearest", ["angle", "distance", "seen"])


class AngleDistanceEncoder:
    """Relative angle and distance of the nearest obstacle: formulas (1) and (2).

    ``angle_bins`` is H (rows, 15 degree intervals), ``distance_bins`` is W (columns,
    5 px intervals); state = a' * W + d'. With nothing in range the observation is
    angle 0, distance = sensor range, which formula (2) puts in the last column (W - 1),
    a column no object in range reaches; its reward is Algorithm 2 at d = range.
    """

    name = "angle-distance"

    def __init__(self, sensor_range: float = 100.0, angle_bins: int = 25, distance_bins: int = 20) -> None:
        if angle_bins < 2 or distance_bins < 2:
            raise ConfigError(
                f"angle and distance bins must be at least 2, got {angle_bins}, {distance_bins}"
            )
        if not sensor_range > 0:
            raise ConfigError(f"sensor range must be positive, got {sensor_range!r}")
        self.sensor_range = float(sensor_range)
        self.h = angle_bins
        self.w = distance_bins
        self.n_states = angle_bins * distance_bins
        self._none = Nearest(0.0, self.sensor_range, False)

    def observe(self, bearings: list[float], distances: list[float]) -> Nearest:
        if not distances:
            return self._none
        d = min(distances)  # the first of the nearest, at C speed
        if d >= self.sensor_range:
            return self._none
        return Nearest(bearings[distances.index(d)], d, True)

    def indices(self, obs: Nearest) -> tuple[int, int]:
        """(a', d'): formula (1) a' = a / 360 * (H - 1) and (2) d' = d / 100 * (W - 1),
        truncated to integers and clamped into the matrix."""
        a = int(obs.angle / 360.0 * (self.h - 1))
        d = int(min(obs.distance, self.sensor_range) / self.sensor_range * (self.w - 1))
        return min(max(a, 0), self.h - 1), min(max(d, 0), self.w - 1)

    def state(self, obs: Nearest) -> int:
        h, w = self.h, self.w  # indices(), inlined (it runs twice a step)
        a = int(obs.angle / 360.0 * (h - 1))
        d = int(min(obs.distance, self.sensor_range) / self.sensor_range * (w - 1))
        return (a if 0 <= a < h else (0 if a < 0 else h - 1)) * w + (
            d if 0 <= d < w else (0 if d < 0 else w - 1)
        )

    def lookahead(self, obs: Nearest, action: int, motion: Motion) -> Nearest:
        """Formulas (3) and (4): where the same nearest object will be after the action.
        Wait neither turns nor moves: its prediction is the observation itself."""
        if not obs.seen or action == WAIT:
            return obs
        turn, v = _step(action, motion)
        a1, d1 = _relative(obs.angle, obs.distance, turn, v)
        if d1 >= self.sensor_range:
            return self._none
        return Nearest(a1, d1, True)

    def reward(self, obs: Nearest) -> float:
        """Algorithm 2 on the predicted distance d_{t+1}."""
        return distance_reward(obs.distance)


def distance_reward(d: float) -> float:
    """Algorithm 2: -10 closer than 10 px, 10 closer than 20 px, else the distance itself.
    (``fleet.host.batch.distance_rewards`` is the same over arrays.)"""
    return -10.0 if d < 10 else (10.0 if d < 20 else d)


def front_reward(n: int) -> float:
    """Algorithm 3: minus the number of objects in Front, or 5 when it is empty.
    (``fleet.host.batch.front_rewards`` is the same over arrays.)"""
    return -float(n) if n > 0 else 5.0


# --------------------------------------------------------------------------- approach 2
FRONT, RIGHT, REAR, LEFT = 0, 1, 2, 3


#: How many objects lie in each cardinal partition (clockwise from Front), plus the scan they
#: came from (the geometric look-ahead needs it) and, with the second sensor, how many of each
#: partition's objects are agents.
Partitions = namedtuple(
    "Partitions", ["counts", "bearings", "distances", "agents", "kinds"], defaults=[(), (), (), ()]
)


def partition_of(bearing: float, n: int = 4) -> int:
    """``n`` sectors of 360/n degrees, the first centred on Front, then clockwise (with 4: Front
    0, Right 90, Rear 180, Left 270)."""
    if n == 4:
        return int(((bearing + 45.0) % 360.0) // 90.0) % 4
    width = 360.0 / n
    return int(((bearing + width / 2.0) % 360.0) // width) % n


class CardinalEncoder:
    """Cardinal partitions (Fig. 3), generalised as the paper's section 5.1 proposes.

    ``partitions`` (N, default 4) sectors clockwise from Front; each has a value: its level,
    0 for no object, then with ``levels`` = 2 (the paper's) 1 for any, with 3 1 for "a few"
    (1..``few_max`` objects) and 2 for "many"; with ``second_sensor``, each level above 0
    splits into obstacles only (2l - 1) or with an agent among them (2l). The state is the
    values read as the digits of a number, Front the most significant: with the paper's
    settings, index = 8F + 4R + 2B + L, 16 states; with 3 levels, 81.

    ``lookahead="paper"`` rotates the partitions by one per turn (Fig. 5: a left turn brings
    the Left partition to the Front, a right turn the Right one); ``"geometric"`` turns and
    moves the scanned points one step and bins them again. The reward (Algorithm 3) counts
    the Front partition's objects.
    """

    name = "cardinal"

    def __init__(
        self,
        lookahead: str = "paper",
        partitions: int = 4,
        levels: int = 2,
        few_max: int = 2,
        second_sensor: bool = False,
    ) -> None:
        from fleet.wire.learner_config import (  # lazy: kept off the lean agent process
            LEVELS,
            MAX_PARTITIONS,
            cardinal_values,
        )

        if lookahead not in ("paper", "geometric"):
            raise ConfigError(f"lookahead must be 'paper' or 'geometric', got {lookahead!r}")
        if not (isinstance(partitions, int) and 2 <= partitions <= MAX_PARTITIONS):
            raise ConfigError(f"partitions must be an integer in 2-{MAX_PARTITIONS}, got {partitions!r}")
        if levels not in LEVELS:
            raise ConfigError(f"levels must be 2 or 3, got {levels!r}")
        if not (isinstance(few_max, int) and few_max >= 1):
            raise ConfigError(f"few_max must be a positive integer, got {few_max!r}")
        self.mode = lookahead
        self.n, self.levels, self.few_max, self.second_sensor = (
            partitions,
            levels,
            few_max,
            bool(second_sensor),
        )
        self.values = cardinal_values(levels, self.second_sensor)
        self.n_states = self.values**partitions  # portable: integers
        self._paper = partitions == 4 and levels == 2 and not self.second_sensor

    def _bin(self, bearings, kinds) -> tuple[tuple, tuple]:
        n = self.n
        c = [0] * n
        if kinds is None:
            for b in bearings:
                c[partition_of(b, n)] += 1
            return tuple(c), ()
        a = [0] * n
        for b, k in zip(bearings, kinds):
            p = partition_of(b, n)
            c[p] += 1
            a[p] += k
        return tuple(c), tuple(a)

    def observe(
        self, bearings: list[float], distances: list[float], n_obstacles: int | None = None
    ) -> Partitions:
        """The partitions of a scan; ``n_obstacles``: how many of its first entries are
        obstacles (the second sensor: the rest are agents; ignored without it)."""
        kinds = None
        if self.second_sensor:
            if n_obstacles is None:
                raise ConfigError(
                    "the second sensor needs the world's count of obstacles in each scan "
                    "(a world started with --second-sensor)"
                )
            k = max(0, min(int(n_obstacles), len(bearings)))
            kinds = (0,) * k + (1,) * (len(bearings) - k)
        counts, agents = self._bin(bearings, kinds)
        if self.mode == "geometric":
            return Partitions(counts, tuple(bearings), tuple(distances), agents, kinds or ())
        return Partitions(counts, (), (), agents)

    def _level(self, count: int) -> int:
        if count == 0:
            return 0
        return 1 if self.levels == 2 or count <= self.few_max else 2

    def state(self, obs: Partitions) -> int:
        if self._paper:
            f, r, b, left = obs.counts
            return (
                ((1 if f else 0) << 3) | ((1 if r else 0) << 2) | ((1 if b else 0) << 1) | (1 if left else 0)
            )
        idx, base = 0, self.values
        agents = obs.agents if self.second_sensor else None
        for i, c in enumerate(obs.counts):
            v = self._level(c)
            if agents is not None and v:
                v = 2 * v - (0 if agents[i] else 1)
            idx = idx * base + v
        return idx

    def lookahead(self, obs: Partitions, action: int, motion: Motion) -> Partitions:
        if self.mode == "paper":
            s = turn_sign(action)
            if s == 0:
                return obs
            c, a = obs.counts, obs.agents
            if s < 0:  # turn left: each partition moves one clockwise (Left -> Front -> Right ...)
                return Partitions(c[-1:] + c[:-1], (), (), a[-1:] + a[:-1] if a else ())
            return Partitions(c[1:] + c[:1], (), (), a[1:] + a[:1] if a else ())  # right: Right -> Front
        if action == WAIT:
            return obs  # no turn, no move: the same scan
        turn, v = _step(action, motion)
        bs, ds = [], []
        for b0, d0 in zip(obs.bearings, obs.distances):
            a1, d1 = _relative(b0, d0, turn, v)
            bs.append(a1)
            ds.append(d1)
        counts, agents = self._bin(bs, obs.kinds if self.second_sensor else None)
        return Partitions(counts, tuple(bs), tuple(ds), agents, obs.kinds)

    def reward(self, obs: Partitions) -> float:
        """Algorithm 3 on the Front partition after the rotation."""
        return front_reward(obs.counts[FRONT])


def encoder_of(config, sensor_range: float = 100.0):
    """The encoder of a LearnerConfig."""
    return make_encoder(
        config.approach,
        sensor_range,
        config.lookahead,
        config.angle_bins,
        config.distance_bins,
        config.partitions,
        config.levels,
        config.few_max,
        config.second_sensor,
    )


def make_encoder(
    approach: str,
    sensor_range: float = 100.0,
    lookahead: str = "paper",
    angle_bins: int = 25,
    distance_bins: int = 20,
    partitions: int = 4,
    levels: int = 2,
    few_max: int = 2,
    second_sensor: bool = False,
):
    """The encoder for an approach name; ConfigError names the valid ones."""
    if approach == "angle-distance":
        return AngleDistanceEncoder(sensor_range, angle_bins, distance_bins)
    if approach == "cardinal":
        return CardinalEncoder(lookahead, partitions, levels, few_max, second_sensor)
    raise ConfigError(f"approach must be one of {', '.join(APPROACHES)}, got {approach!r}")
