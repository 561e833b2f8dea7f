"""Every cart of a baggage scenario as a PettingZoo ``ParallelEnv``
(``fleet.env.baggage_parallel_env(scenario="hall", carts=8)``): the carts learn together to
carry bags between the stations, each on its own observation, with no central control.

The world is `fleet run --scenario NAME`'s (walls, stations, lanes, bags, the stations'
contract net: every idle cart answers the calls, as in process), one ``step`` one world tick,
as ``fleet.env.parallel``. Observations, actions and rewards are ``fleet/Baggage-v0``'s
(``fleet.env.baggage``) for every cart at once:

- **Observation**: ``Box((2 * k_nearest + 2,), float32)``: the nearest ``k_nearest`` objects
  in range, nearest first, each (bearing / 360, distance / sensor range), padded with (0, 1),
  then the goal reading (its bearing / 360 and distance / sensor range, at most 10).
- **Action**: ``Discrete(4)``. A cart in a Wait is frozen ``wait_ticks`` ticks: its action is
  ignored and ``infos[cart]["frozen"]`` says so (it stays in ``agents``).
- **Reward** per tick: ``delivery_reward`` for each bag it delivered, ``progress`` times the px
  of route it made toward its goal (none on the tick its goal changes), minus
  ``collision_penalty`` for a collision step or a contact step (its move cancelled:
  ``contact="block"``, a scenario's default; ``contact="pass"`` lets carts through one another).
- **Info**: ``frozen``, the tick's ``delivered``, ``collided``, ``blocked`` and ``moved`` (px), its ``task``
  (0 idle, 1 to a pickup, 2 loaded), and the fleet's bag figures (``bags``, shared).
- Truncated after ``max_cycles`` ticks; nothing terminates (the bags keep coming).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fleet.env.baggage import GOAL_RANGES, cart_observation, contact_fields, tick_reward
from fleet.env.common import RendersWorld
from fleet.wire.actions import N_ACTIONS
from fleet.wire.errors import ConfigError
from fleet.wire.scenario import load_scenario
from fleet.wire.world_config import WorldConfig
from fleet.world.sim import World

__all__ = [
    "BaggageParallelEnv",
]


class BaggageParallelEnv(RendersWorld, ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "fleet_baggage_v0", "render_fps": 10}

    def __init__(
        self,
        scenario: str = "hall",
        carts: int = 8,
        k_nearest: int = 8,
        max_cycles: int = 37_500,
        delivery_reward: float = 10.0,
        progress: float = 0.01,
        collision_penalty: float = 0.1,
        contact: str | None = None,
        render_mode: str | None = None,
        render_scale: float = 0.5,
    ) -> None:
        sc = load_scenario(scenario)  # (a scenario without stations is refused there)
        if not (isinstance(carts, int) and not isinstance(carts, bool) and 1 <= carts <= 1000):
            raise ConfigError(f"carts must be 1-1000, got {carts!r}")
        for name, v in (
            ("delivery_reward", delivery_reward),
            ("progress", progress),
            ("collision_penalty", collision_penalty),
        ):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a finite number, 0 or more, got {v!r}")
        self.base = WorldConfig(**contact_fields(sc, contact), n_agents=carts)
        self.k, self.max_cycles = int(k_nearest), int(max_cycles)
        self.delivery_reward, self.progress, self.collision_penalty = (
            delivery_reward,
            progress,
            collision_penalty,
        )
        self.render_mode, self.render_scale = render_mode, render_scale
        self.possible_agents = [f"cart_{i}" for i in range(carts)]
        self.agents: list[str] = []
        self.world: World | None = None
        self._seeds = np.random.default_rng(self.base.seed)
        self._obs_space = spaces.Box(0.0, GOAL_RANGES, (2 * self.k + 2,), np.float32)
        self._act_space = spaces.Discrete(N_ACTIONS)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    # ------------------------------------------------------------------ the carts' view
    def _observe(self) -> dict:
        """Every cart's observation (as fleet/Baggage-v0's), from one scan of this tick: the
        deciders' part is the world's own (kept for the next step), the whole is every cart's."""
        w, k, rng = self.world, self.k, self.base.sensor_range
        self._sensing, whole = w.sense_all()
        return {
            name: cart_observation(b, d, g, k, rng)
            for name, b, d, g in zip(
                self.possible_agents, whole.bearings, whole.distances, w.goals_of(np.arange(len(w.ids)))
            )
        }

    def _remaining(self) -> list:
        w = self.world
        return [w.cargo.guide.remaining(aid, x, y) for aid, (x, y) in zip(w.ids, w.pos.tolist())]

    # ------------------------------------------------------------------ the API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._seeds = np.random.default_rng(int(seed))
        else:
            seed = int(self._seeds.integers(0, 2**62))
        self.world = World(self.base.replace(seed=int(seed)))
        self.agents = self.possible_agents[:]
        self.cycles = 0
        zero = {"delivered": 0, "collided": False, "blocked": False, "moved": 0.0}
        return self._observe(), self._infos(dict.fromkeys(self.world.ids, zero))

    def step(self, actions: dict):
        w = self.world
        if w is None:
            raise RuntimeError("call reset() before step()")
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict of cart name -> action, got {type(actions).__name__}")
        acts = {}
        for name, v in actions.items():
            if name not in self.possible_agents:
                raise ValueError(
                    f"unknown cart {name!r}: the carts are cart_0...cart_{len(self.possible_agents) - 1}"
                )
            if isinstance(v, (bool, np.bool_)) or not self._act_space.contains(v):
                raise ValueError(f"the action of {name} must be an integer in 0-3 (Discrete(4)), got {v!r}")
            acts[int(name[5:])] = int(v)
        s = self._sensing  # (this tick's, taken when it was observed)
        w.cargo.answer_here(s.tick, s.ids, s.poses, s.tasks)  # every idle cart answers the stations' calls
        goal_before = [w.cargo.dispatch.goal(aid) for aid in w.ids]
        before = self._remaining()
        ev = w.step(acts)
        self.cycles += 1
        after = self._remaining()
        delivered = dict.fromkeys(w.ids, 0)
        for b in ev.bags.delivered:
            delivered[w.cargo.dispatch.bags[b].cart] += 1
        hit, moved, met = set(ev.collided), set(ev.moved), set(ev.blocked)
        rewards, mine = {}, {}
        for k, (name, aid) in enumerate(zip(self.possible_agents, w.ids)):
            rewards[name] = float(
                tick_reward(
                    self,
                    delivered[aid],
                    int(aid in hit or aid in met),
                    before[k],
                    after[k],
                    w.cargo.dispatch.goal(aid) == goal_before[k],
                )
            )
            mine[aid] = {
                "delivered": delivered[aid],
                "collided": aid in hit,
                "blocked": aid in met,
                "moved": ev.step if aid in moved else 0.0,
            }
        done = self.cycles >= self.max_cycles
        obs, infos = self._observe(), self._infos(mine)
        terms = dict.fromkeys(self.agents, False)
        truncs = dict.fromkeys(self.agents, done)
        if done:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def _infos(self, mine: dict) -> dict:
        """Each cart's info: ``mine`` (this tick's delivered, collided, moved), frozen, its task, the bags."""
        w = self.world
        bags, frozen = w.cargo.figures(w.tick), (w.frozen > 0).tolist()
        task = w.cargo.dispatch.task
        return {
            name: {"frozen": f, **mine[aid], "task": task.get(aid, 0), "bags": bags}
            for name, aid, f in zip(self.possible_agents, w.ids, frozen)
        }
