"""One cart as a Gymnasium ``Env`` (``gymnasium.make("fleet/Cart-v0")``): it learns, the other
carts of the world run their own SARSA (the paper's learners), or a policy you give.

One ``step`` is one decision of the cart: its action is applied with the others' decisions,
and the world then ticks on while the cart waits (a Wait freezes it ``wait_ticks`` ticks), so the
next observation is the cart's next decision. Observations and actions are those of
``FleetParallelEnv`` (the paper's discrete states, four actions; an action outside
``action_space`` is a ValueError). The reward of a step is the sum of the cart's per-tick
rewards over the ticks the step spans (Algorithm 2 or 3 on each tick's scan, scaled by
``reward_scale``): a Wait's ten ticks count ten times, so the return does not grow with how
often the cart decides. ``info`` holds the step's ``ticks``, ``collisions``, ``leaves`` and
``moved`` (px), the cart's own totals (``cart``) and the fleet's (``totals``);
``env.totals`` and ``env.collisions_per_distance()`` are the cart's own. ``gymnasium.make``
truncates an episode after ``max_episode_steps=3000`` decisions (the env itself after
``max_cycles`` world ticks). ``others`` is "sarsa" (each
other cart learns with its own SARSA, seeded from the root seed and its id, as in `fleet run`)
or a callable ``(agent_id, observation) -> action``. From 32 other carts on (``batch="auto"``),
their SARSA learners are stepped together with numpy, bit for bit the same
(``fleet.host.batch.stepper_of``).
"""

from __future__ import annotations

import gymnasium
import numpy as np

from fleet.agent.learner import build_learner
from fleet.env.parallel import FleetParallelEnv
from fleet.host.batch import keep_scans, stepper_of
from fleet.wire.learner_config import LearnerConfig

__all__ = [
    "CartEnv",
]


class CartEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        approach: str = "angle-distance",
        cart: int = 0,
        others="sarsa",
        observation: str = "state",
        max_cycles: int = 37_500,
        render_mode: str | None = None,
        batch: str = "auto",
        reward_scale: float | None = None,
        **world,
    ) -> None:
        self.par = FleetParallelEnv(
            approach=approach,
            observation=observation,
            max_cycles=max_cycles,
            render_mode=render_mode,
            reward_scale=reward_scale,
            **world,
        )
        self.batch = batch
        self.cart, self.name = int(cart), f"agent_{int(cart)}"
        if self.name not in self.par.possible_agents:
            raise ValueError(f"cart {cart} is not one of the {len(self.par.possible_agents)} agents")
        self.others, self.approach, self.render_mode = others, approach, render_mode
        self.observation_space = self.par.observation_space(self.name)
        self.action_space = self.par.action_space(self.name)
        self._learners = None  # the other carts' stepper (fleet.host.batch.stepper_of)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**62))
        obs, infos = self.par.reset(seed=seed, options=options)
        cfg = self.par.world.config
        self._learners = None
        if self.others == "sarsa":
            lconf = LearnerConfig(approach=self.approach, wait_enabled=cfg.wait_enabled)
            self._learners = stepper_of(
                {
                    aid: build_learner(cfg.to_dict(), lconf, aid)
                    for aid in self.par.world.ids
                    if aid != self.cart
                },
                lconf,
                cfg.sensor_range,
                self.batch,
            )
        self._obs = obs
        return obs[self.name], infos[self.name]

    def _others(self) -> dict:
        w = self.par.world
        keep = w.frozen == 0  # (the env's agents: slot k is agent k)
        keep[w._slot[self.cart]] = False
        ids = [w.ids[k] for k in np.flatnonzero(keep).tolist()]
        if self._learners is not None:
            s = self.par._sensing  # every cart's scan, in slot order
            counts, fb, fd = keep_scans(keep, s.counts, s.flat_b, s.flat_d)
            acts, _, _ = self._learners.step(ids, counts, fb, fd)
            return {f"agent_{aid}": a for aid, a in zip(ids, acts)}
        if callable(self.others):
            return {f"agent_{aid}": int(self.others(aid, self._obs[f"agent_{aid}"])) for aid in ids}
        return {}

    def step(self, action):
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise ValueError(f"the action must be an integer in 0-3 (Discrete(4)), got {action!r}")
        acts = self._others()
        acts[self.name] = int(action)
        total, ticks, hit, left, moved = 0.0, 0, 0, 0, 0.0
        while True:
            obs, rewards, _, truncs, infos = self.par.step(acts)
            self._obs = obs
            me = infos[self.name]
            total += rewards[self.name]  # every tick the step spans (a Wait's too)
            ticks += 1
            hit, left, moved = hit + me["collided"], left + me["left"], moved + me["moved"]
            if truncs[self.name] or not me["frozen"]:
                break
            acts = self._others()  # the cart waits: the others go on
        info = {
            "ticks": ticks,
            "collisions": hit,
            "leaves": left,
            "moved": moved,
            "frozen": me["frozen"],
            "cart": self.totals,
            "totals": dict(self.par.totals),
        }
        return obs[self.name], total, False, bool(truncs[self.name]), info

    @property
    def totals(self) -> dict:
        """The cart's own collisions, leaves and pixels travelled this episode."""
        info = self.par._mine
        k = self.par.world._slot[self.cart] if self.par.world is not None else None
        if k is None:
            return {"collisions": 0, "leaves": 0, "distance": 0.0}
        return {
            "collisions": int(info["collisions"][k]),
            "leaves": int(info["leaves"][k]),
            "distance": float(info["distance"][k]),
        }

    def collisions_per_distance(self) -> float:
        """The cart's own collisions per pixel travelled this episode."""
        t = self.totals
        return t["collisions"] / t["distance"] if t["distance"] > 0 else 0.0

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()
