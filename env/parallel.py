"""fleet's world as a PettingZoo ``ParallelEnv``: the same World and encoders as `fleet run`.

One ``step`` is one world tick. Every agent is in ``agents`` from ``reset`` until the episode is
truncated (``max_cycles`` ticks; nobody is ever terminated: carts do not die). An agent in a
Wait is frozen for ``wait_ticks`` ticks: it stays in ``agents`` (PettingZoo's API tests require
that an agent present is never revived), its action is ignored, and ``infos[agent]["frozen"]``
says so; it is still observed and rewarded.

- **Observations** (``observation="state"``, the default): the paper's discrete state,
  ``Discrete(500)`` for angle-distance (formulas 1 and 2) or ``Discrete(16)`` for cardinal
  (Fig. 3), as ``np.int64``. ``observation="raw"`` (for function approximation): a flat
  ``Box(2 * k_nearest,)`` of float32, the nearest ``k_nearest`` objects in range, nearest first,
  each (bearing / 360, distance / sensor range), padded with (0, 1) (nothing there: at the
  range); ``observation="raw-2d"``: the same as ``Box(k_nearest, 2)``.
- **Actions**: ``Discrete(4)``: 0 KeepGoing, 1 TurnLeft, 2 TurnRight, 3 Wait (Wait acts as
  KeepGoing with ``wait=False``). Anything else (7, -1, "1", 3.7), or an agent that is not
  one of ``possible_agents``, is a ValueError.
- **Rewards**: the approach's reward (Algorithm 2 for angle-distance, Algorithm 3 for cardinal)
  of the observation the action led to, i.e. of the world's next scan: the quantity the paper's
  look-ahead predicts, every tick, times ``reward_scale``: by default 1 / sensor range for
  angle-distance (Algorithm 2's -10 to 100 becomes -0.1 to 1) and 1/5 for cardinal (its 5 for
  an empty Front becomes 1); ``reward_scale=1`` gives the paper's values.
  ``infos[agent]["scan"]`` (with ``scan_in_info=True``) carries the raw scan (bearings,
  distances) for learners that look ahead themselves, as the paper's SARSA does.
- **Infos**: per agent, ``frozen`` (in a Wait), this tick's ``collided`` and ``left`` (bools)
  and ``moved`` (px), the agent's own ``collisions``, ``leaves`` and ``distance`` so far, and
  ``blocked`` (``contact="block"``: its move this tick was cancelled; its reward is then at
  most the approach's ``CONTACT_REWARD``, ``env.totals["contacts"]`` counts them): plain
  numbers only, so that CPython's cyclic collector does not track a thousand new dicts a tick
  (the episode's totals are ``env.totals``).
- **Arrays**: ``step_arrays(actions)`` takes one action per agent (``possible_agents``' order)
  and gives observations, rewards, terminations and truncations as arrays (and ``totals``):
  ``step``'s numbers without a dict per agent, for vectorised trainers.
- **Options**: every world setting of `fleet run`, by its option's name (``agents``,
  ``obstacles``, ``size="WxH"``, ``border``, ``seed``, ``tick_rate``, ``wait``, ``speed``,
  ``turn``, ``wait_ticks``, ``sensor_range``, ``obstacle_radius``, ``agent_size``,
  ``border_spacing``, ``distance``, ``respawn_heading``) or by ``WorldConfig``'s field name; the
  same keys in ``reset(options=...)`` change them for that episode (others are ignored).
- **Ground truth**: ``env.totals`` counts this episode's collisions, collision events, leaves
  and pixels travelled, as `fleet run`'s summary does; ``env.collisions_per_distance()``.
- **Seeds**: ``reset(seed=s)`` builds the world of root seed ``s`` (obstacles, starts), as `fleet
  run --seed s` does; ``reset()`` without a seed builds the next one of the env's own sequence.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fleet.env.common import RendersWorld
from fleet.rules import angle_distance, cardinal
from fleet.wire.actions import N_ACTIONS
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import APPROACHES
from fleet.wire.world_config import WorldConfig, parse_size
from fleet.world.sim import World, heading_vectors

__all__ = [
    "FleetParallelEnv",
    "INFO_KEYS",
    "OBSERVATIONS",
    "OPTION_FIELDS",
    "TOTALS",
    "episode_rewards",
    "world_config",
]

#: `fleet run`'s option names for world settings, and the WorldConfig fields they set.
OPTION_FIELDS = {"agents": "n_agents", "obstacles": "n_obstacles", "wait": "wait_enabled", "turn": "turn_deg"}
#: The observations an env gives.
OBSERVATIONS = ("state", "raw", "raw-2d")
#: The episode's ground-truth counters (``env.totals``), the world's events as the monitor counts them.
TOTALS = ("collisions", "collision_events", "leaves", "distance", "contacts")
#: An agent's ``infos`` entry, in this order.
INFO_KEYS = ("frozen", "collided", "left", "moved", "collisions", "leaves", "distance", "blocked")
#: The angle-distance states' cells: 25 angles x 20 distances (the paper's 500).
_ANGLE_CELLS, _DISTANCE_CELLS = angle_distance.ANGLE_BINS, angle_distance.DISTANCE_BINS
#: The state observations' numpy int64 scalars (immutable), one per state, in an object array:
#: indexing it with the states gives an observation dict's values in one call, no new scalar
#: per agent.
_STATE_OBJECTS = np.array(tuple(np.arange(_ANGLE_CELLS * _DISTANCE_CELLS, dtype=np.int64)), dtype=object)


def world_config(settings: dict, base: WorldConfig | None = None) -> WorldConfig:
    """A WorldConfig from `fleet run` option names or field names (unknown keys: ConfigError)."""
    fields = set(WorldConfig.__dataclass_fields__)
    changes = {}
    for k, v in settings.items():
        if k == "size":
            changes["width"], changes["height"] = (float(x) for x in parse_size(v))
        elif OPTION_FIELDS.get(k, k) in fields:
            changes[OPTION_FIELDS.get(k, k)] = v
        else:
            raise ConfigError(f"no world setting {k!r}")
    return (base or WorldConfig()).replace(**changes)


def episode_rewards(approach: str, bounds: np.ndarray, fb: np.ndarray, fd: np.ndarray, sensor_range: float):
    """(states, rewards) of each scan (scan i's entries from ``bounds[i]`` to ``bounds[i + 1]``):
    the approach's state index and its reward (``fleet.rules``: Algorithm 2 on the nearest
    distance, Algorithm 3 on the objects in Front)."""
    if approach == "cardinal":
        return cardinal.states_and_rewards(bounds, fb)
    return angle_distance.states_and_rewards(bounds, fb, fd, sensor_range, _ANGLE_CELLS, _DISTANCE_CELLS)


class FleetParallelEnv(RendersWorld, ParallelEnv):
    metadata = {
        "name": "fleet_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        approach: str = "angle-distance",
        observation: str = "state",
        k_nearest: int = 8,
        max_cycles: int = 37_500,
        render_mode: str | None = None,
        scan_in_info: bool = False,
        render_scale: float = 0.5,
        reward_scale: float | None = None,
        **world,
    ) -> None:
        if approach not in APPROACHES:
            raise ConfigError(f"approach must be one of {', '.join(APPROACHES)}, got {approach!r}")
        if observation not in OBSERVATIONS:
            raise ConfigError(f"observation must be one of {', '.join(OBSERVATIONS)}, got {observation!r}")
        self.approach, self.observation, self.k = approach, observation, int(k_nearest)
        self.max_cycles, self.render_mode, self.scan_in_info = int(max_cycles), render_mode, scan_in_info
        self.render_scale = render_scale
        self.config = world_config(world)
        if reward_scale is None:
            reward_scale = 1.0 / self.config.sensor_range if approach == "angle-distance" else 0.2
        if not (isinstance(reward_scale, (int, float)) and math.isfinite(reward_scale) and reward_scale > 0):
            raise ConfigError(f"reward_scale must be a positive number, got {reward_scale!r}")
        self.reward_scale = float(reward_scale)
        self.possible_agents = [f"agent_{i}" for i in range(self.config.n_agents)]
        self.agents: list[str] = []
        self.world: World | None = None
        self.totals: dict = {}
        self.cycles = 0
        self._seeds = np.random.default_rng(self.config.seed)
        self._state_space = spaces.Box(-1.0, 2.0, (4 * self.config.n_agents,), np.float32)

    # ------------------------------------------------------------------ spaces (cached)
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        if self.observation == "raw":
            return spaces.Box(0.0, 1.0, (2 * self.k,), np.float32)
        if self.observation == "raw-2d":
            return spaces.Box(0.0, 1.0, (self.k, 2), np.float32)
        return spaces.Discrete(16 if self.approach == "cardinal" else _ANGLE_CELLS * _DISTANCE_CELLS)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return spaces.Discrete(4)

    @property
    def state_space(self) -> spaces.Space:
        return self._state_space

    # ------------------------------------------------------------------ the episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._seeds = np.random.default_rng(int(seed))
        else:
            seed = int(self._seeds.integers(0, 2**62))
        known = {
            k: v
            for k, v in (options or {}).items()
            if k == "size" or OPTION_FIELDS.get(k, k) in WorldConfig.__dataclass_fields__
        }
        cfg = world_config({**known, "seed": int(seed)}, self.config)
        if cfg.n_agents != self.config.n_agents:
            raise ConfigError(
                "the number of agents is the env's own (possible_agents): give it to the constructor"
            )
        self.world = World(cfg)
        self._id_of = {name: k for k, name in enumerate(self.possible_agents)}
        self._ids = list(
            range(len(self.possible_agents))
        )  # (the world's agent ids, in possible_agents' order)
        if self.world.ids != self._ids:  # (the world's slots are its ids' positions)
            raise RuntimeError(
                "an env's world must hold agents 0..n-1 in slots 0..n-1"
            )  # (its events index slots)
        self.cycles = 0
        self.totals = dict.fromkeys(TOTALS, 0)
        self.totals["distance"] = 0.0
        n = len(self.possible_agents)
        self._mine = {
            "collisions": np.zeros(n, np.int64),
            "leaves": np.zeros(n, np.int64),
            "distance": np.zeros(n),
        }  # each agent's own, by slot
        self._tick = {
            "collided": np.zeros(n, bool),
            "left": np.zeros(n, bool),
            "moved": np.zeros(n),
            "blocked": np.zeros(n, bool),
        }
        self.agents = self.possible_agents[:]
        self._all_false = dict.fromkeys(self.agents, False)
        self._sensing = self.world.sense_all()[1]
        obs, _, infos = self._observe()
        return obs, infos

    def step(self, actions: dict):
        # not world/cycle.py: PettingZoo's caller owns the loop (one call, one tick)
        self._advance(self._checked(actions))
        obs, rewards, infos = self._observe()
        done = self.cycles >= self.max_cycles
        terms = self._all_false.copy()  # (every agent is in ``agents`` until the end: a copy, not fromkeys)
        truncs = dict.fromkeys(self.agents, True) if done else self._all_false.copy()
        if done:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def step_arrays(self, actions) -> tuple:
        """``step`` for a vectorised trainer: ``actions`` an integer array (or list) of one
        action per agent of ``possible_agents``, in that order; returns (observations: the
        states as an int64 array (n,), or the raw ones (n, 2k) or (n, k, 2) float32; rewards
        (n,); terminations (n,) bool; truncations (n,) bool; ``totals``), the same numbers as
        ``step`` (a test compares them), without a dict per agent. After the last cycle
        ``agents`` is empty, as with ``step``."""
        a = np.asarray(actions)
        n = len(self.possible_agents)
        if (
            a.shape != (n,)
            or a.dtype.kind not in "iu"
            or (n and (int(a.min()) < 0 or int(a.max()) >= N_ACTIONS))
        ):
            raise ValueError(
                f"actions must be {n} integers in 0-3 (one per agent, in possible_agents' order), got "
                f"an array of shape {a.shape} and dtype {a.dtype}"
            )
        self._advance(a)  # (one per slot: the world reads the deciders' own)
        obs, rewards = self._arrays()
        done = self.cycles >= self.max_cycles
        if done:
            self.agents = []
        return obs, rewards * self.reward_scale, np.zeros(n, bool), np.full(n, done), dict(self.totals)

    def _advance(self, actions) -> None:
        """One world tick on ``actions`` ({agent id: action}, or an array of one per slot):
        the episode's and each agent's counts, and the next scans."""
        w = self.world
        ev = w.step(actions)
        t = self.totals
        t["collisions"] += len(ev.collided)
        t["collision_events"] += len(ev.entered)
        t["leaves"] += len(ev.left)
        t["distance"] += ev.distance
        t["contacts"] += len(ev.blocked)
        tick, mine = self._tick, self._mine
        for k in ("collided", "left", "moved", "blocked"):
            tick[k][:] = 0
        # (the events' ids index the slots: an env's world never adds or drops one, checked at reset)
        for name, ids in (("collided", ev.collided), ("left", ev.left), ("blocked", ev.blocked)):
            if ids:
                tick[name][ids] = True
        if ev.moved:
            tick["moved"][ev.moved] = ev.step
        mine["collisions"] += tick["collided"]
        mine["leaves"] += tick["left"]
        mine["distance"] += tick["moved"]
        self.cycles += 1
        self._sensing = w.sense_all()[1]  # every cart's scan, the deciding ones' for the world

    def _checked(self, actions: dict):
        """{agent id: action} of PettingZoo's {name: action}, or an array of one action per slot
        where the dict names every agent in possible_agents' order; ValueError for an agent that
        is not one of possible_agents or an action that is not one of Discrete(4)'s."""
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict of agent name -> action, got {type(actions).__name__}")
        vals = list(actions.values())
        n, plain = len(vals), False
        if n and list(map(type, vals)).count(int) == n:  # plain ints only (bool is not one)
            # (one byte each, converted in C: the quickest way found, docs/performance.md)
            try:
                a = np.frombuffer(bytes(vals), np.uint8)
            except ValueError:  # (outside 0-255: the loop below says which)
                a = None
            plain = a is not None and int(a.max()) < N_ACTIONS
        if plain and list(actions) == self.possible_agents:  # (the commonest case: every agent, in order)
            return a
        id_of, out = self._id_of, {}
        ks = list(map(id_of.get, actions))
        if plain and None not in ks:
            return dict(zip(ks, vals))  # (the common case, checked in C: known names, plain ints in 0-3)
        for a, v in actions.items():
            k = id_of.get(a)
            if k is None:
                raise ValueError(
                    f"unknown agent {a!r}: the agents are {self.possible_agents[0]}..."
                    f"{self.possible_agents[-1]}"
                )
            if type(v) is int and 0 <= v < N_ACTIONS:  # (the common case: a plain int; bool is not one)
                out[k] = v
                continue
            if isinstance(v, (bool, np.bool_)) or not self.action_space(None).contains(v):
                raise ValueError(f"the action of {a} must be an integer in 0-3 (Discrete(4)), got {v!r}")
            out[k] = int(v)
        return out

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(observations, unscaled rewards) of every agent as arrays, in slot order, from this
        tick's scans (those in a Wait are looked at without touching the world)."""
        w, s = self.world, self._sensing  # every agent's scan, in slot order (World.sense_all)
        R = w.config.sensor_range
        states, rewards = episode_rewards(self.approach, s.bounds, s.flat_b, s.flat_d, R)
        blocked = self._tick["blocked"]
        if w.config.contact == "block" and blocked.any():  # a contact's reward (fleet.rules' CONTACT_REWARD)
            worse = (cardinal if self.approach == "cardinal" else angle_distance).CONTACT_REWARD
            rewards = np.where(blocked, np.minimum(rewards, worse), rewards)
        if self.observation in ("raw", "raw-2d"):
            counts = s.counts
            raw = self._nearest_k(counts, s.flat_b, s.flat_d, R)
            return (raw.reshape(len(counts), -1) if self.observation == "raw" else raw), rewards
        return states.astype(np.int64), rewards

    def _observe(self):
        """Observations, rewards and infos of every agent, as PettingZoo's dicts."""
        w = self.world
        obs_a, rewards = self._arrays()
        names = self.possible_agents
        if obs_a.ndim == 1:  # the states: numpy int64 scalars, one shared object per state
            obs = dict(zip(names, _STATE_OBJECTS[obs_a].tolist()))
        else:
            obs = dict(zip(names, obs_a))  # (each agent's row)
        rew = dict(zip(names, (rewards * self.reward_scale).tolist()))
        tick, mine = self._tick, self._mine
        # One dict display per agent (quicker than a copy of a template and seven stores:
        # docs/performance.md). Plain numbers only: a dict of them is not tracked by the cyclic collector,
        # one holding a dict is (docs/performance.md). Keys in INFO_KEYS' order.
        infos = {
            n: {
                "frozen": f,
                "collided": c,
                "left": lf,
                "moved": mv,
                "collisions": nc,
                "leaves": nl,
                "distance": d,
                "blocked": bk,
            }
            for n, f, c, lf, mv, nc, nl, d, bk in zip(
                names,
                (w.frozen > 0).tolist(),
                tick["collided"].tolist(),
                tick["left"].tolist(),
                tick["moved"].tolist(),
                mine["collisions"].tolist(),
                mine["leaves"].tolist(),
                mine["distance"].tolist(),
                tick["blocked"].tolist(),
            )
        }
        if self.scan_in_info:
            s = self._sensing
            for n, b, d in zip(names, s.bearings, s.distances):
                infos[n]["scan"] = (b, d)
        return obs, rew, infos

    def _nearest_k(self, counts, fb, fd, R) -> np.ndarray:
        out = np.zeros((len(counts), self.k, 2), dtype=np.float32)
        out[:, :, 1] = 1.0
        row = np.repeat(np.arange(len(counts)), counts)
        order = np.lexsort((fd, row))  # by scan, nearest first
        rank = np.arange(len(order)) - np.repeat(np.cumsum(counts) - counts, counts)
        keep = rank < self.k
        o = order[keep]
        out[row[o], rank[keep], 0] = fb[o] / 360.0
        out[row[o], rank[keep], 1] = np.minimum(fd[o] / R, 1.0)
        return out

    # ------------------------------------------------------------------ the rest of the API
    def collisions_per_distance(self) -> float:
        """This episode's ground truth as `fleet run`'s summary counts it: collisions (decision
        steps closer than the collision distance) per pixel travelled."""
        d = self.totals["distance"]
        return self.totals["collisions"] / d if d > 0 else 0.0

    def state(self) -> np.ndarray:
        """The global state: every agent's position (as a share of the world's size) and heading
        (cos, sin), agent by agent."""
        w = self.world
        pos = w.pos / np.array([w.width, w.height])
        cos_h, sin_h = heading_vectors(w.directions)  # (the headings' tabled vectors: portable)
        return np.column_stack([pos, cos_h[w.turns], sin_h[w.turns]]).astype(np.float32).ravel()
