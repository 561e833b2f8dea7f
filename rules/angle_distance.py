"""The paper's first approach: the relative angle and distance of the nearest obstacle (section
3.1, formulas 1 and 2), its look-ahead (formulas 3 and 4) and its reward (Algorithm 2).

The observation is the nearest object in range: its bearing a (degrees, clockwise from the
heading) and distance d (px); with nothing in range, angle 0 and d = the sensor range, which
formula (2) puts in the last column, a column no object in range reaches. The state is the cell
of the H x W matrix (H = 25 angle rows of 15 degrees, W = 20 distance columns of 5 px)::

    a' = a / 360 * (H - 1)      (1)        d' = d / range * (W - 1)      (2)

truncated and clamped into the matrix, state = a' * W + d'. The reward (Algorithm 2) of the
predicted distance d_{t+1}: -10 closer than 10 px (a collision), 10 closer than 20 px (the
safe distance), else d_{t+1} itself.

Three forms of each rule, the same operations in the same order, so the same bits
(tests/rules/test_forms.py): one scan at a time in pure Python
(``AngleDistanceEncoder.transition``: the lean agent process), many flat scans over numpy
(``nearest_array``, ``lookahead_array``, ``states_array``, ``rewards_array``: the batch
learners and fleet.env), and one compiled pass over flat scans (``states_rewards_loop``:
fleet.env with the compiled forms on). A flat scan is every scan's entries in one array, scan
k's from ``bounds[k]`` to ``bounds[k + 1]`` (or ``counts[k]`` of them).
"""

from __future__ import annotations

import math

from fleet.rules import compiled
from fleet.rules.lookahead import TURN_SIGN, Motion, relative, relative_array
from fleet.wire.actions import WAIT
from fleet.wire.errors import ConfigError

__all__ = [
    "ANGLE_BINS",
    "COLLISION_PX",
    "CONTACT_REWARD",
    "DISTANCE_BINS",
    "SAFE_PX",
    "AngleDistanceEncoder",
    "lookahead_array",
    "nearest_array",
    "rewards_array",
    "states_and_rewards",
    "states_array",
    "states_rewards_loop",
]

#: Table 1: H angle rows and W distance columns, 500 states.
ANGLE_BINS, DISTANCE_BINS = 25, 20
#: Algorithm 2's thresholds: closer than COLLISION_PX is a collision, closer than SAFE_PX is
#: inside the safe distance.
COLLISION_PX, SAFE_PX = 10, 20
#: The reward of a decision whose move was cancelled (``contact = "block"``: the cart met
#: something): Algorithm 2's collision reward, as a collision closer than COLLISION_PX gets
#: (docs/paper.md, interpretation 30). A reward above it is brought down to it.
CONTACT_REWARD = -10.0


# --------------------------------------------------------------------------- one scan
class AngleDistanceEncoder:
    """The approach for one scan at a time (the lean agent process's form): ``transition``, one
    decision's states and reward, the whole rule in one pass (the other approach's
    ``CardinalEncoder`` has the same method, over its ``observe``, ``state``, ``lookahead`` and
    ``reward``).

    ``angle_bins`` is H (rows), ``distance_bins`` W (columns)."""

    name = "angle-distance"
    #: a contact's reward (``CONTACT_REWARD``)
    contact_reward = CONTACT_REWARD

    def __init__(
        self, sensor_range: float = 100.0, angle_bins: int = ANGLE_BINS, distance_bins: int = DISTANCE_BINS
    ) -> None:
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

    def transition(
        self, bearings: list[float], distances: list[float], action: int, motion: Motion, n_obstacles=None
    ) -> tuple[int, int, float]:
        """One decision's (S_t, S_t+1, R_t+1) on a scan: the state of its observation, and the
        state and reward of the observation's look-ahead for ``action``. ``n_obstacles`` is
        ignored: this approach does not tell obstacles from agents."""
        rng = self.sensor_range
        # the observation: the first of the scan's nearest objects in range (min's first), or
        # none seen, (0, the range)
        angle, distance = 0.0, rng
        if distances:
            d = min(distances)
            if d < rng:
                angle, distance = bearings[distances.index(d)], d
        # (3), (4): where the same object will be after the action (out of range: none seen);
        # Wait neither turns nor moves, and nothing seen stays unseen
        angle1, distance1 = angle, distance
        if distance < rng and action != WAIT:
            angle1, distance1 = relative(angle, distance, TURN_SIGN[action] * motion.turn_deg, motion.speed)
            if distance1 >= rng:
                angle1, distance1 = 0.0, rng
        # (1), (2) of each: a' * W + d', truncated to integers and clamped into the matrix (a
        # distance past the range lands in the last column by the clamp, as by min(d, range))
        h, w = self.h, self.w
        states = []
        for x, y in ((angle, distance), (angle1, distance1)):
            a = int(x / 360.0 * (h - 1))
            d = int(y / rng * (w - 1))
            states.append(
                (a if 0 <= a < h else (0 if a < 0 else h - 1)) * w
                + (d if 0 <= d < w else (0 if d < 0 else w - 1))
            )
        # Algorithm 2 on the predicted distance: -10 closer than COLLISION_PX, 10 closer than
        # SAFE_PX, else the distance
        r = -10.0 if distance1 < COLLISION_PX else (10.0 if distance1 < SAFE_PX else distance1)
        return states[0], states[1], r


# --------------------------------------------------------------------------- flat scans, numpy
def nearest_array(counts, fb, fd, sensor_range: float):
    """(angle, distance, seen) of each flat scan's nearest object in range (``observe``: the
    first of the smallest distance), ``counts[k]`` entries each; none: angle 0, the range."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    k = len(counts)
    angle = np.zeros(k)
    dist = np.full(k, float(sensor_range))
    seen = np.zeros(k, dtype=bool)
    nonempty = np.nonzero(counts)[0]
    if len(nonempty):
        starts = (np.cumsum(counts) - counts)[nonempty]
        dmin = np.minimum.reduceat(fd, starts)
        row_of = np.repeat(np.arange(len(nonempty)), counts[nonempty])
        at_min = np.flatnonzero(fd == dmin[row_of])
        # (ascending: each row's minima in order, every row has one)
        rows_at = row_of[at_min]
        first = np.empty(len(at_min), dtype=bool)
        first[:1] = True
        np.not_equal(rows_at[1:], rows_at[:-1], out=first[1:])
        # the first minimum of each row, as min() keeps
        kmin = at_min[first]
        ok = dmin < sensor_range
        rows = nonempty[ok]
        angle[rows], dist[rows], seen[rows] = fb[kmin[ok]], dmin[ok], True
    return angle, dist, seen


def lookahead_array(angle, dist, seen, actions, turn_of, v_of, sensor_range: float):
    """(angle, distance) of each observation (``nearest_array``'s) after its action: formulas (3)
    and (4) for those that see (out of range: none seen, angle 0 and the range); Wait's and
    the unseen ones' unchanged. ``turn_of``, ``v_of``: each action code's turn and step."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    k = len(angle)
    a1 = np.zeros(k)
    d1 = np.full(k, float(sensor_range))
    wait = seen & (actions == WAIT)
    a1[wait], d1[wait] = angle[wait], dist[wait]
    js = np.nonzero(seen & (actions != WAIT))[0]
    if len(js):
        aj = actions[js]
        ang, dd = relative_array(angle[js], dist[js], turn_of[aj], v_of[aj])
        keep = dd < sensor_range
        a1[js[keep]], d1[js[keep]] = ang[keep], dd[keep]
    return a1, d1


def states_array(angle, dist, h: int, w: int, sensor_range: float):
    """``AngleDistanceEncoder.state`` of each (angle, distance).

    Clamped before the truncation, which gives the same index for every finite value and keeps a
    huge one (a forged scan's) from overflowing the cast."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    a = np.clip(angle / 360.0 * (h - 1), 0, h - 1).astype(np.int64)
    d = np.clip(np.minimum(dist, sensor_range) / sensor_range * (w - 1), 0, w - 1).astype(np.int64)
    return a * w + d


def rewards_array(d):
    """``AngleDistanceEncoder.reward`` (Algorithm 2) of each distance."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    return np.where(d < COLLISION_PX, -10.0, np.where(d < SAFE_PX, 10.0, d))


# --------------------------------------------------------------------------- flat scans, compiled
def states_rewards_loop(fb, fd, bounds, rng, h, w, states, rewards) -> None:
    """Each flat scan's state of its nearest object (the first of the smallest distance, seen
    within ``rng``) and the reward of its distance, into ``states`` and ``rewards``: the
    numpy forms' operations in their order (clamped, then truncated)."""
    for i in range(len(bounds) - 1):
        best = math.inf
        k = -1
        for j in range(bounds[i], bounds[i + 1]):
            if fd[j] < best:
                best = fd[j]
                k = j
        angle, dist = (fb[k], best) if k >= 0 and best < rng else (0.0, rng)
        a = angle / 360.0 * float(h - 1)
        a = min(max(a, 0.0), float(h - 1))
        d = min(dist, rng) / rng * float(w - 1)
        d = min(max(d, 0.0), float(w - 1))
        states[i] = int(a) * w + int(d)
        rewards[i] = -10.0 if dist < COLLISION_PX else (10.0 if dist < SAFE_PX else dist)


def states_and_rewards(bounds, fb, fd, sensor_range: float, h: int = ANGLE_BINS, w: int = DISTANCE_BINS):
    """(states int64, rewards float64) of every flat scan: the compiled pass where the compiled
    forms are on, else the numpy forms (the same numbers)."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    if compiled.enabled():
        n = len(bounds) - 1
        states, rewards = np.empty(n, np.int64), np.empty(n)
        compiled.jit(states_rewards_loop)(
            fb, fd, bounds, float(sensor_range), int(h), int(w), states, rewards
        )
        return states, rewards
    angle, dist, _ = nearest_array(bounds[1:] - bounds[:-1], fb, fd, sensor_range)
    return states_array(angle, dist, h, w, sensor_range), rewards_array(dist)
