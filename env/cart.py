"""One cart as a Gymnasium ``Env`` (``gymnasium.make("fleet/Cart-v0")``): it learns, the other
carts of the world run their own SARSA (the paper's learners), or a policy you give.

One ``step`` is one decision of the cart: its action is applied with the others' decisions,
and the world then ticks on while the cart waits (a Wait freezes it ``wait_ticks`` ticks), so the
next observation is the cart's next decision. Observations, actions and rewards are those of
``FleetParallelEnv`` (the paper's discrete states, four actions, Algorithm 2 or 3 on the next
scan); the episode is truncated after ``max_cycles`` world ticks. ``others`` is "sarsa" (each
other cart learns with its own SARSA, seeded from the root seed and its id, as in `fleet run`)
or a callable ``(agent_id, observation) -> action``.
"""

from __future__ import annotations

import gymnasium

from fleet.agent.learner import build_learner
from fleet.env.parallel import FleetParallelEnv
from fleet.wire.learner_config import LearnerConfig


class CartEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, approach: str = "angle-distance", cart: int = 0, others="sarsa", observation: str = "state",
                 max_cycles: int = 37_500, render_mode: str | None = None, **world) -> None:
        self.par = FleetParallelEnv(approach=approach, observation=observation, max_cycles=max_cycles,
                                    render_mode=render_mode, scan_in_info=True, **world)
        self.cart, self.name = int(cart), f"agent_{int(cart)}"
        if self.name not in self.par.possible_agents:
            raise ValueError(f"cart {cart} is not one of the {len(self.par.possible_agents)} agents")
        self.others, self.approach, self.render_mode = others, approach, render_mode
        self.observation_space = self.par.observation_space(self.name)
        self.action_space = self.par.action_space(self.name)
        self._learners: dict = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**62))
        obs, infos = self.par.reset(seed=seed, options=options)
        cfg = self.par.world.config
        self._learners = {}
        if self.others == "sarsa":
            lconf = LearnerConfig(approach=self.approach, wait_enabled=cfg.wait_enabled)
            self._learners = {aid: build_learner(cfg.to_dict(), lconf, aid) for aid in self.par.world.ids
                              if aid != self.cart}
        self._obs, self._infos = obs, infos
        return obs[self.name], infos[self.name]

    def _others(self) -> dict:
        acts = {}
        for name, info in self._infos.items():
            aid = int(name[6:])
            if aid == self.cart or info["frozen"]:
                continue
            if self._learners:
                acts[name] = self._learners[aid].step(*info["scan"]).action
            elif callable(self.others):
                acts[name] = int(self.others(aid, self._obs[name]))
        return acts

    def step(self, action):
        acts = self._others()
        acts[self.name] = int(action)
        while True:
            obs, rewards, _, truncs, infos = self.par.step(acts)
            self._obs, self._infos = obs, infos
            if truncs[self.name] or not infos[self.name]["frozen"]:
                break
            acts = self._others()                     # the cart waits: the others go on
        info = {k: v for k, v in infos[self.name].items() if k != "scan"}
        return obs[self.name], rewards[self.name], False, bool(truncs[self.name]), info

    def render(self):
        return self.par.render()

    def close(self) -> None:
        self.par.close()
