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
from fleet.wire.errors import ConfigError

# Plain namedtuples and classes, not dataclasses: importing dataclasses (and inspect) costs
# the onboard process about 1.4 MiB.

#: What a learner knows about its own body: speed (px per tick) and turn step (degrees).
Motion = namedtuple("Motion", ["speed", "turn_deg"], defaults=[1.0, 10.0])

# An encoder has ``name``, ``n_states`` and four methods: ``observe(bearings, distances)``,
# ``state(obs) -> int``, ``lookahead(obs, action, motion) -> obs`` and ``reward(obs) -> float``.


_MOVES: dict = {}  # (action, motion) -> _step's result: a learner's motion never changes


def _step(action: int, motion: Motion) -> tuple[float, float, float]:
    """The agent's move for an action, in its current frame: (turn rad, dx, dy)."""
    move = _MOVES.get((action, motion))
    if move is None:
        turn = math.radians(turn_sign(action) * motion.turn_deg)
        move = (turn, 0.0, 0.0) if action == WAIT else (turn, motion.speed * math.cos(turn),
                                                         motion.speed * math.sin(turn))
        if len(_MOVES) < 64:
            _MOVES[(action, motion)] = move
    return move


def _relative(b_deg: float, d: float, turn: float, mx: float, my: float) -> tuple[float, float]:
    """Bearing and distance of a point seen at (b, d) after turning by ``turn`` and moving
    to (mx, my): formulas (3) and (4), with a signed clockwise bearing."""
    b = math.radians(b_deg)
    ox = d * math.cos(b) - mx      # D_{t+1} = O - (x, y)_{t+1}        (3)
    oy = d * math.sin(b) - my
    d1 = math.sqrt(ox * ox + oy * oy)  # d_{t+1} = sqrt(x_D^2 + y_D^2)   (4), literally: the batch
    #                                    learners compute the same with numpy, bit for bit
    if ox == 0.0 and oy == 0.0:
        return 0.0, d1  # on the point itself: bearing 0 (atan2 would read the zeros' signs)
    a1 = (math.degrees(math.atan2(oy, ox) - turn)) % 360.0  # angle from the new V, clockwise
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
            raise ConfigError(f"angle and distance bins must be at least 2, got {angle_bins}, {distance_bins}")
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
        d = min(distances)                  # the first of the nearest, at C speed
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
        h, w = self.h, self.w                       # indices(), inlined (it runs twice a step)
        a = int(obs.angle / 360.0 * (h - 1))
        d = int(min(obs.distance, self.sensor_range) / self.sensor_range * (w - 1))
        return (a if 0 <= a < h else (0 if a < 0 else h - 1)) * w + (d if 0 <= d < w else (0 if d < 0 else w - 1))

    def lookahead(self, obs: Nearest, action: int, motion: Motion) -> Nearest:
        """Formulas (3) and (4): where the same nearest object will be after the action.
        Wait neither turns nor moves: its prediction is the observation itself."""
        if not obs.seen or action == WAIT:
            return obs
        turn, mx, my = _step(action, motion)
        a1, d1 = _relative(obs.angle, obs.distance, turn, mx, my)
        if d1 >= self.sensor_range:
            return self._none
        return Nearest(a1, d1, True)

    def reward(self, obs: Nearest) -> float:
        """Algorithm 2 on the predicted distance d_{t+1}."""
        d = obs.distance
        if d < 10:
            return -10.0
        if d < 20:
            return 10.0
        return d


# --------------------------------------------------------------------------- approach 2
FRONT, RIGHT, REAR, LEFT = 0, 1, 2, 3


#: How many objects lie in each cardinal partition (Front, Right, Rear, Left), plus the scan
#: they came from (the geometric look-ahead needs it).
Partitions = namedtuple("Partitions", ["counts", "bearings", "distances"], defaults=[(), ()])


def partition_of(bearing: float) -> int:
    """Four 90 degree sectors centred on Front (0), Right (90), Rear (180), Left (270)."""
    return int(((bearing + 45.0) % 360.0) // 90.0) % 4


class CardinalEncoder:
    """Cardinal partitions with obstacle presence as a 4-bit index (Fig. 3): 16 states.

    Bits go clockwise from Front, Front the most significant: index = 8F + 4R + 2B + L.
    ``lookahead="paper"`` rotates the partitions by the action (Fig. 5): a left turn brings
    the Left partition to the Front, a right turn the Right one; ``"geometric"`` turns and
    moves the scanned points one step and bins them again.
    """

    name = "cardinal"
    n_states = 16

    def __init__(self, lookahead: str = "paper") -> None:
        if lookahead not in ("paper", "geometric"):
            raise ConfigError(f"lookahead must be 'paper' or 'geometric', got {lookahead!r}")
        self.mode = lookahead

    def observe(self, bearings: list[float], distances: list[float]) -> Partitions:
        c = [0, 0, 0, 0]
        for b in bearings:
            c[partition_of(b)] += 1
        if self.mode == "geometric":
            return Partitions(tuple(c), tuple(bearings), tuple(distances))
        return Partitions(tuple(c))

    def state(self, obs: Partitions) -> int:
        f, r, b, left = (1 if n else 0 for n in obs.counts)
        return (f << 3) | (r << 2) | (b << 1) | left

    def lookahead(self, obs: Partitions, action: int, motion: Motion) -> Partitions:
        if self.mode == "paper":
            f, r, b, left = obs.counts
            s = turn_sign(action)
            if s < 0:   # turn left: Left -> Front -> Right -> Rear -> Left
                return Partitions((left, f, r, b))
            if s > 0:   # turn right: Right -> Front -> Left -> Rear -> Right
                return Partitions((r, b, left, f))
            return obs
        if action == WAIT:
            return obs  # no turn, no move: the same scan
        turn, mx, my = _step(action, motion)
        bs, ds = [], []
        for b0, d0 in zip(obs.bearings, obs.distances):
            a1, d1 = _relative(b0, d0, turn, mx, my)
            bs.append(a1)
            ds.append(d1)
        c = [0, 0, 0, 0]
        for b in bs:
            c[partition_of(b)] += 1
        return Partitions(tuple(c), tuple(bs), tuple(ds))

    def reward(self, obs: Partitions) -> float:
        """Algorithm 3 on the Front partition after the rotation."""
        n = obs.counts[FRONT]
        return -float(n) if n > 0 else 5.0


APPROACHES = ("angle-distance", "cardinal")


def make_encoder(approach: str, sensor_range: float = 100.0, lookahead: str = "paper",
                 angle_bins: int = 25, distance_bins: int = 20):
    """The encoder for an approach name; ConfigError names the valid ones."""
    if approach == "angle-distance":
        return AngleDistanceEncoder(sensor_range, angle_bins, distance_bins)
    if approach == "cardinal":
        return CardinalEncoder(lookahead)
    raise ConfigError(f"approach must be one of {', '.join(APPROACHES)}, got {approach!r}")
