"""The paper's second approach: cardinal partitions and the objects in each (section 3.1, Figs.
2, 3 and 5), and its reward (Algorithm 3), generalised as section 5.1 proposes.

The scan is binned into ``partitions`` sectors (4 by default: Front, Right, Rear, Left), the
first centred on the heading, then clockwise. Each partition has a value: its level, 0 for no
object, then with ``levels`` = 2 (the paper's) 1 for any; with 3, 1 for "a few" (1..``few_max``)
and 2 for "many"; with the second sensor, each level above 0 splits into obstacles only
(2l - 1) or with an agent among them (2l). The state reads the values as the digits of a number,
Front the most significant: with the paper's settings, index = 8F + 4R + 2B + L (Fig. 3), 16
states.

The look-ahead (``"paper"``, Fig. 5) rotates the partitions by one per turn: a left turn brings
the Left partition to the Front, a right turn the Right one; ``"geometric"`` turns and moves the
scanned points one step (formulas 3 and 4) and bins them again. The reward (Algorithm 3) of the
predicted Front partition: minus its number of objects, or 5 when it is empty.

Three forms of each rule, the same operations in the same order, so the same bits
(tests/rules/test_forms.py): one scan in pure Python (``partition_of`` and ``CardinalEncoder``:
the lean agent process), many flat scans over numpy (``partition_counts``,
``states_array``, ``rotated_array``, ``rewards_array``: the paper's settings, for the batch
learners and fleet.env), and one compiled pass (``states_rewards_loop``).
"""

from __future__ import annotations

from collections import namedtuple

from fleet.rules import compiled
from fleet.rules.lookahead import Motion, move_of, relative
from fleet.wire.actions import TURN_LEFT, TURN_RIGHT, WAIT, turn_sign
from fleet.wire.errors import ConfigError

__all__ = [
    "CONTACT_REWARD",
    "FRONT",
    "LEFT",
    "REAR",
    "RIGHT",
    "CardinalEncoder",
    "Partitions",
    "partition_counts",
    "partition_of",
    "rewards_array",
    "rotated_array",
    "states_and_rewards",
    "states_array",
    "states_rewards_loop",
]

#: The reward of a decision whose move was cancelled (``contact = "block"``: the cart met
#: something): Algorithm 3's for one object in Front, as if the thing met stood there (docs/
#: paper.md, interpretation 30). A reward above it is brought down to it.
CONTACT_REWARD = -1.0

FRONT, RIGHT, REAR, LEFT = 0, 1, 2, 3

#: How many objects lie in each partition (clockwise from Front), plus the scan they came from
#: (the geometric look-ahead needs it) and, with the second sensor, how many of each
#: partition's objects are agents.
Partitions = namedtuple(
    "Partitions", ["counts", "bearings", "distances", "agents", "kinds"], defaults=[(), (), (), ()]
)


# --------------------------------------------------------------------------- one scan
def partition_of(bearing: float, n: int = 4) -> int:
    """``n`` sectors of 360/n degrees, the first centred on Front, then clockwise (with 4: Front
    0, Right 90, Rear 180, Left 270)."""
    if n == 4:
        return int(((bearing + 45.0) % 360.0) // 90.0) % 4
    width = 360.0 / n
    return int(((bearing + width / 2.0) % 360.0) // width) % n


class CardinalEncoder:
    """The approach as a learner's encoder: ``observe``, ``state``, ``lookahead``, ``reward``
    and ``transition``, one decision's states and reward from them (the module's docstring
    gives the rule; the other approach's ``AngleDistanceEncoder`` has the same methods)."""

    name = "cardinal"
    #: a contact's reward (``CONTACT_REWARD``)
    contact_reward = CONTACT_REWARD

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
        self.n, self.levels, self.few_max = partitions, levels, few_max
        self.second_sensor = bool(second_sensor)
        self.values = cardinal_values(levels, self.second_sensor)
        # portable: integers
        self.n_states = self.values**partitions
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
            if s < 0:
                # turn left: each partition moves one clockwise (Left -> Front -> Right ...)
                return Partitions(c[-1:] + c[:-1], (), (), a[-1:] + a[:-1] if a else ())
            # turn right: Right -> Front
            return Partitions(c[1:] + c[:1], (), (), a[1:] + a[:1] if a else ())
        if action == WAIT:
            # no turn, no move: the same scan
            return obs
        turn, v = move_of(action, motion)
        bs, ds = [], []
        for b0, d0 in zip(obs.bearings, obs.distances):
            a1, d1 = relative(b0, d0, turn, v)
            bs.append(a1)
            ds.append(d1)
        counts, agents = self._bin(bs, obs.kinds if self.second_sensor else None)
        return Partitions(counts, tuple(bs), tuple(ds), agents, obs.kinds)

    def reward(self, obs: Partitions) -> float:
        """Algorithm 3 on the Front partition after the rotation: minus its number of objects,
        or 5 when it is empty."""
        n = obs.counts[FRONT]
        return -float(n) if n > 0 else 5.0

    def transition(
        self, bearings, distances, action: int, motion: Motion, n_obstacles=None
    ) -> tuple[int, int, float]:
        """One decision's (S_t, S_t+1, R_t+1) on a scan: the state of its partitions, and the
        state and reward of their look-ahead for ``action``."""
        obs = self.observe(bearings, distances, n_obstacles)
        nxt = self.lookahead(obs, action, motion)
        return self.state(obs), self.state(nxt), self.reward(nxt)


# --------------------------------------------------------------------------- flat scans, numpy
#: Fig. 5 on (F, R, B, L) rows: a left turn brings Left to the Front, (L, F, R, B); a right turn
#: brings Right to the Front, (R, B, L, F).
_LEFT_TURN, _RIGHT_TURN = [3, 0, 1, 2], [1, 2, 3, 0]


def partition_counts(counts, fb):
    """Objects per partition (Front, Right, Rear, Left) of each flat scan: shape (k, 4)."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    k = len(counts)
    row_of = np.repeat(np.arange(k), counts)
    part = (((fb + 45.0) % 360.0) // 90.0).astype(np.int64) % 4
    return np.bincount(row_of * 4 + part, minlength=4 * k).reshape(k, 4)


def states_array(c):
    """Fig. 3's index of each row of partition counts (presence bits, Front the most
    significant)."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    bits = (c > 0).astype(np.int64)
    return (bits[:, 0] << 3) | (bits[:, 1] << 2) | (bits[:, 2] << 1) | bits[:, 3]


def rotated_array(c, actions):
    """The paper's look-ahead (Fig. 5) of each row of partition counts after its action."""
    out = c.copy()
    left, right = actions == TURN_LEFT, actions == TURN_RIGHT
    out[left] = c[left][:, _LEFT_TURN]
    out[right] = c[right][:, _RIGHT_TURN]
    return out


def rewards_array(front):
    """``CardinalEncoder.reward`` (Algorithm 3) of each count of objects in Front."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    return np.where(front > 0, -front.astype(float), 5.0)


# --------------------------------------------------------------------------- flat scans, compiled
def states_rewards_loop(fb, bounds, states, rewards) -> None:
    """Each flat scan's Fig. 3 state and Algorithm 3 reward (of its observed Front), into
    ``states`` and ``rewards``: the numpy forms' operations in their order."""
    for i in range(len(bounds) - 1):
        c0, c1, c2, c3 = 0, 0, 0, 0
        for j in range(bounds[i], bounds[i + 1]):
            q = int(((fb[j] + 45.0) % 360.0) // 90.0) % 4
            if q == 0:
                c0 += 1
            elif q == 1:
                c1 += 1
            elif q == 2:
                c2 += 1
            else:
                c3 += 1
        states[i] = (int(c0 > 0) << 3) | (int(c1 > 0) << 2) | (int(c2 > 0) << 1) | int(c3 > 0)
        rewards[i] = -float(c0) if c0 > 0 else 5.0


def states_and_rewards(bounds, fb):
    """(states int64, rewards float64) of every flat scan, the paper's settings: the compiled
    pass where the compiled forms are on, else the numpy forms (the same numbers)."""
    import numpy as np  # lazy: the lean agent process imports this module without numpy

    if compiled.enabled():
        n = len(bounds) - 1
        states, rewards = np.empty(n, np.int64), np.empty(n)
        compiled.jit(states_rewards_loop)(fb, bounds, states, rewards)
        return states, rewards
    c = partition_counts(bounds[1:] - bounds[:-1], fb)
    return states_array(c), rewards_array(c[:, 0])
