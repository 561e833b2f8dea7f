"""The learner protocol: what every learner fleet runs is, and what it sees each decision.

Every learner, built in (SARSA and its kin, the goal-directed learners, the reactive
controller) or a plug-in (``--learner module:Class``, docs/learners.md), is a ``Learner``:

- constructed as ``Class(config, motion, rng, sensor_range, qtable=None)``: its
  ``LearnerConfig``, its body's ``Motion`` (speed, turn step), its own generator and its
  sensor's range, and a table to start from;
- ``step(bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) ->
  Decision``: one decision on what its sensors say now, returning the action the world
  applies, the step's reward and the states the update used. ``bearings`` and ``distances``:
  its scan (degrees clockwise from its heading, px), obstacles first; ``n_obstacles``: how
  many of the scan's first entries are obstacles (the second sensor's, else None); ``goal``:
  [bearing, distance] of its next waypoint (a scenario's carts, for learners that read it,
  else None); ``predicted``: a list of [bearing, distance], where neighbours are expected next
  tick (``--intents-ahead``, else None); ``job``: its task (``fleet.wire.bids``: 0 idle, 1 to a
  pickup, 2 loaded; for learners with a delivery reward, else None);
- ``bumped()``: the world says the move of the last decision's action was cancelled (``contact
  = "block"``: the cart met a cart, an obstacle, a wall or the border, docs/baggage.md
  "Contact"; its bumper, read before the next ``step``). The base does nothing; SARSA and its
  kin give that decision the approach's contact reward (``fleet.rules``' ``CONTACT_REWARD``);
- ``q`` (its ``QTable``: what checkpoints save and load, the dashboard shows and the digest
  covers; a learner with nothing to learn keeps an empty one), ``steps`` (decisions taken),
  ``config`` and ``rng``.

A step's arguments are made in one place, ``fleet.agent.carry.ScalarStepper.step`` (from the
flat scans every transport carries), for the agent process, the learner host and the in-process
runner alike; a batch of learners stepped with numpy (``fleet.host.batch``) reads the same flat
scans as arrays.
Pure Python: this runs on the onboard computer.
"""

from __future__ import annotations

import random
from collections import namedtuple

__all__ = ["Decision", "Learner", "agent_rng"]

#: One decision's outcome: the action for the world, and the reward and states for the monitor.
Decision = namedtuple("Decision", ["action", "reward", "state", "next_state"])


def agent_rng(seed: int, agent_id: int) -> random.Random:
    """A learner's own generator, derived from the root seed and its id (stdlib only)."""
    return random.Random(f"fleet:{seed}:agent:{agent_id}")


class Learner:
    """The base of every learner (the module's docstring gives the protocol): it keeps what it
    is given and counts its steps; ``step`` is the learner's own."""

    name = "learner"

    def __init__(self, config, motion, rng: random.Random, sensor_range: float = 100.0, qtable=None) -> None:
        self.config = config
        self.motion = motion
        self.rng = rng
        self.sensor_range = float(sensor_range)
        self.q = qtable
        self.steps = 0

    def step(self, bearings, distances, n_obstacles=None, goal=None, predicted=None, job=None) -> Decision:
        raise NotImplementedError(f"{type(self).__name__} has no step")

    def bumped(self) -> None:
        """The last decision's move was cancelled (contact block): nothing, unless the learner
        learns from it."""
