"""One cart of a baggage scenario as a Gymnasium ``Env`` (``gymnasium.make("fleet/Baggage-v0")``):
it learns to carry bags between the stations; the other carts are driven by the reactive
baseline (``fleet.agent.reactive.ReactiveController``), or by a policy you give.

The world is `fleet run --scenario NAME`'s (walls, stations, lanes, bags: fleet.baggage.cargo),
the same World, bags and routes. One ``step`` is one decision of the cart, as in
``fleet/Cart-v0``: its action is applied with the others' decisions, and the world ticks on
while the cart waits (a Wait freezes it ``wait_ticks`` ticks).

- **Observation**: ``Box((2 * k_nearest + 2,), float32)``: the nearest ``k_nearest`` objects in
  range, nearest first, each (bearing / 360, distance / sensor range), padded with (0, 1), then
  the goal reading (the next waypoint's bearing / 360 and its distance / sensor range, at most 10).
- **Action**: ``Discrete(4)``: 0 KeepGoing, 1 TurnLeft, 2 TurnRight, 3 Wait.
- **Reward** per step, summed over the ticks it spans: ``delivery_reward`` for each bag the
  cart delivers; ``progress`` times the px of route it made toward its goal (the remaining route
  length's drop: the shortest lane route from its next waypoint, plus the straight line to
  it; none on the tick its goal changes); ``collision_penalty`` times each collision step, or
  contact step (its move cancelled: ``contact="block"``, a scenario's default; ``contact="pass"``
  lets carts through one another as the paper's world does).
- **Info**: the step's ``ticks``, ``delivered``, ``collisions``, ``contacts`` and ``moved`` (px), the cart's
  task (0 idle, 1 to a pickup, 2 loaded) and the fleet's bag figures (``bags``).
- ``gymnasium.make`` truncates an episode after ``max_episode_steps=3000`` decisions (the env
  itself after ``max_cycles`` world ticks); nothing terminates it (the bags keep coming).
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
from gymnasium import spaces

from fleet.agent.reactive import ReactiveController
from fleet.env.common import RendersWorld
from fleet.rules.lookahead import Motion
from fleet.wire.actions import ACTIONS
from fleet.wire.errors import ConfigError
from fleet.wire.scenario import load_scenario
from fleet.wire.world_config import CONTACTS, WorldConfig
from fleet.world.sim import World

__all__ = [
    "BaggageEnv",
    "GOAL_RANGES",
    "cart_observation",
    "contact_fields",
    "tick_reward",
]

#: The farthest goal distance an observation tells, in sensor ranges (beyond: this).
GOAL_RANGES = 10.0


def cart_observation(b: list, d: list, goal: list, k: int, sensor_range: float) -> np.ndarray:
    """A cart's observation: its scan's ``k`` nearest objects, nearest first, each (bearing /
    360, distance / sensor range), padded with (0, 1) (nothing there: at the range), then its
    goal reading (bearing / 360, distance / sensor range, at most GOAL_RANGES)."""
    out = np.zeros(2 * k + 2, dtype=np.float32)
    out[1 : 2 * k : 2] = 1.0
    for i, (dist, bear) in enumerate(sorted(zip(d, b))[:k]):
        out[2 * i], out[2 * i + 1] = bear / 360.0, min(dist / sensor_range, 1.0)
    out[-2], out[-1] = goal[0] / 360.0, min(goal[1] / sensor_range, GOAL_RANGES)
    return out


def contact_fields(sc, contact: str | None) -> dict:
    """The WorldConfig fields of scenario ``sc`` with ``contact`` ("pass" or "block") in place
    of its own (None: the scenario's, "block" unless its file says otherwise)."""
    fields = sc.world_fields()
    if contact is not None:
        if contact not in CONTACTS:
            raise ConfigError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
        fields["contact"] = contact
    return fields


def tick_reward(
    env, delivered: int, collided: int, before: float | None, after: float | None, same_goal: bool
) -> float:
    """A cart's reward for one tick under ``env``'s weights: ``delivery_reward`` per bag it
    delivered, minus ``collision_penalty`` per collision step, plus ``progress`` per px its
    remaining route shrank (none on the tick its goal changed, or before it has a route)."""
    r = env.delivery_reward * delivered - env.collision_penalty * collided
    if before is not None and after is not None and same_goal:
        r += env.progress * (before - after)
    return r


class BaggageEnv(RendersWorld, gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "hall",
        carts: int = 8,
        cart: int = 0,
        others="reactive",
        k_nearest: int = 8,
        max_cycles: int = 37_500,
        delivery_reward: float = 10.0,
        progress: float = 0.01,
        collision_penalty: float = 0.1,
        contact: str | None = None,
        render_mode: str | None = None,
        render_scale: float = 0.5,
    ) -> None:
        self.scenario = load_scenario(scenario)  # (a scenario file has stations: it is refused without)
        if not (isinstance(carts, int) and 1 <= carts <= 1000) or not (
            isinstance(cart, int) and 0 <= cart < carts
        ):
            raise ConfigError(f"carts must be 1-1000 and cart one of them, got {carts!r} and {cart!r}")
        for name, v in (
            ("delivery_reward", delivery_reward),
            ("progress", progress),
            ("collision_penalty", collision_penalty),
        ):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a finite number, 0 or more, got {v!r}")
        if others != "reactive" and not callable(others):
            raise ConfigError(
                f"others must be 'reactive' or a callable (cart id, observation) -> action, got {others!r}"
            )
        sc = self.scenario
        self.base = WorldConfig(**contact_fields(sc, contact), n_agents=carts)
        self.cart, self.others, self.k = cart, others, int(k_nearest)
        self.max_cycles, self.render_mode, self.render_scale = int(max_cycles), render_mode, render_scale
        self.delivery_reward, self.progress, self.collision_penalty = (
            delivery_reward,
            progress,
            collision_penalty,
        )
        self.observation_space = spaces.Box(0.0, GOAL_RANGES, (2 * self.k + 2,), np.float32)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.world: World | None = None
        self._contacts = 0  # the last step's contact steps (its info's)

    # ------------------------------------------------------------------ the cart's view
    def _observe(self, b: list, d: list, goal: list) -> np.ndarray:
        return cart_observation(b, d, goal, self.k, self.base.sensor_range)

    def _remaining(self) -> float | None:
        """The cart's remaining route to its goal, px (None before its first waypoint)."""
        w = self.world
        x, y = w.pos[w._slot[self.cart]].tolist()
        return w.cargo.guide.remaining(self.cart, x, y)

    # ------------------------------------------------------------------ the API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**62))
        self.world = World(self.base.replace(seed=int(seed)))
        motion = Motion(self.base.speed, self.base.turn_deg)
        self.drivers = {
            a: ReactiveController(motion, self.base.wait_enabled) for a in self.world.ids if a != self.cart
        }
        self.ticks = 0
        obs = self._until_my_turn(None)[0]
        return obs, self._info(0, 0, 0, 0.0)

    def _scan(self):
        s = self.world.sense()
        return s, {aid: k for k, aid in enumerate(s.ids)}

    def _others(self, s, rows) -> dict:
        acts = {}
        for aid, k in rows.items():
            if aid == self.cart:
                continue
            if self.others == "reactive":
                if s.bumps is not None and s.bumps[k]:  # (its bumper: contact block)
                    self.drivers[aid].bumped()
                acts[aid] = self.drivers[aid].decide(s.bearings[k], s.distances[k], s.goals[k][0])
            else:
                acts[aid] = int(self.others(aid, self._observe(s.bearings[k], s.distances[k], s.goals[k])))
        return acts

    def _until_my_turn(self, action: int | None):
        """Tick the world (with ``action`` for the cart at the first tick) until the cart decides
        again: (its observation, reward, delivered, collisions, px moved, truncated)."""
        total, delivered, hit, moved = 0.0, 0, 0, 0.0
        self._contacts = 0  # (this step's contact steps: the info's)
        w, first = self.world, True
        while True:
            s, rows = self._scan()
            if self.cart in rows and not (first and action is not None):
                k = rows[self.cart]
                return (
                    self._observe(s.bearings[k], s.distances[k], s.goals[k]),
                    total,
                    delivered,
                    hit,
                    moved,
                    self.ticks >= self.max_cycles,
                )
            acts = self._others(s, rows)
            w.cargo.answer_here(
                s.tick, s.ids, s.poses, s.tasks
            )  # every idle cart answers the stations' calls
            if first and action is not None:
                acts[self.cart] = int(action)
            first = False
            goal_before = w.cargo.dispatch.goal(self.cart)
            before = self._remaining()
            ev = w.step(acts)
            self.ticks += 1
            bags = ev.bags
            mine = [b for b in bags.delivered if w.cargo.dispatch.bags[b].cart == self.cart]
            delivered += len(mine)
            hit += ev.collided.count(self.cart)
            met = ev.blocked.count(self.cart)
            self._contacts += met
            moved += ev.step if self.cart in ev.moved else 0.0
            total += tick_reward(
                self,
                len(mine),
                min(1, ev.collided.count(self.cart) + met),
                before,
                self._remaining(),
                w.cargo.dispatch.goal(self.cart) == goal_before,
            )
            if self.ticks >= self.max_cycles:
                s, rows = self._scan()
                k = rows.get(self.cart)
                obs = (
                    self._observe(s.bearings[k], s.distances[k], s.goals[k])
                    if k is not None
                    else self._observe([], [], [0.0, 0.0])
                )
                return obs, total, delivered, hit, moved, True

    def step(self, action):
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise ValueError(f"the action must be an integer in 0-3 (Discrete(4)), got {action!r}")
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, delivered, hit, moved, truncated = self._until_my_turn(int(action))
        return obs, float(reward), False, bool(truncated), self._info(delivered, hit, self.ticks, moved)

    def _info(self, delivered: int, hit: int, ticks: int, moved: float) -> dict:
        w = self.world
        return {
            "ticks": ticks,
            "delivered": delivered,
            "collisions": hit,
            "contacts": self._contacts,
            "moved": moved,
            "task": w.cargo.dispatch.task.get(self.cart, 0),
            "bags": w.cargo.figures(w.tick),
        }
