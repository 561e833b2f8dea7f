"""The paper's rules, each written once: one module per rule family, its forms side by side.

- ``geometry``: the sensor's geometry (a point's bearing and distance as a body sees it);
- ``lookahead``: next-state estimation (formulas 3 and 4) and a body's ``Motion``;
- ``angle_distance``: the first approach's observation, state (formulas 1 and 2) and reward
  (Algorithm 2);
- ``cardinal``: the second approach's partitions, state (Fig. 3), look-ahead (Fig. 5) and reward
  (Algorithm 3);
- ``goal``: a cart's goal in a goal-directed learner's state and reward (ours);
- ``compiled``: the switch of the compiled forms (numba, an optional extra).

Each rule has its scalar form (pure Python: what the lean agent process runs), its array form
(numpy, imported inside the functions that use it: the world's scan, the batch learners,
fleet.env) and, where a loop pays, its compiled form, in the one file; tests/rules/test_forms.py
feeds the forms the same inputs and holds them equal, bit for bit. Nothing outside this room
computes a bearing of the scan, a state index or a reward of the paper's.
"""

from __future__ import annotations

from fleet.rules.angle_distance import AngleDistanceEncoder
from fleet.rules.cardinal import CardinalEncoder
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import APPROACHES

__all__ = ["encoder_of", "make_encoder"]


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
    """The encoder of an approach by its name; ConfigError names the valid ones."""
    if approach == "angle-distance":
        return AngleDistanceEncoder(sensor_range, angle_bins, distance_bins)
    if approach == "cardinal":
        return CardinalEncoder(lookahead, partitions, levels, few_max, second_sensor)
    raise ConfigError(f"approach must be one of {', '.join(APPROACHES)}, got {approach!r}")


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
