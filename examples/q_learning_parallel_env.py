"""Train a learner other than the paper's SARSA through PettingZoo's ParallelEnv API, and print
its collisions per pixel travelled beside SARSA's and a random policy's, on the same world.

The learner here is plain tabular Q-learning (Watkins), one table per cart (no sharing: each cart
still learns alone), written with numpy only. Unlike the paper's SARSA it does not look ahead:
it learns from what its actions actually led to (the env's reward is the approach's reward of
the next scan). Run it from a checkout with the rl extra installed (`make test` installs it):

    python examples/q_learning_parallel_env.py                    # angle-distance, 120 s
    python examples/q_learning_parallel_env.py --approach cardinal --seconds 300 --seed 3

Nothing here is tuned: r (exploration), alpha and gamma are the paper's (0.038, 1, 0.8) unless
given.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fleet.agent.learner import build_learner
from fleet.env import parallel_env
from fleet.wire.learner_config import LearnerConfig


def q_learning(env, seed: int, epsilon: float, alpha: float, gamma: float) -> float:
    """Tabular Q-learning on every cart at once (vectorised, one table per cart)."""
    obs, infos = env.reset(seed=seed)
    names = env.possible_agents
    n, n_states, n_actions = len(names), env.observation_space(names[0]).n, env.action_space(names[0]).n
    q = np.zeros((n, n_states, n_actions))
    rng = np.random.default_rng(seed)
    rows = np.arange(n)
    while env.agents:
        s = np.array([obs[a] for a in names])
        acting = ~np.array([infos[a]["frozen"] for a in names])  # a cart in a Wait is not asked
        greedy = q[rows, s].argmax(axis=1)
        explore = rng.random(n) < epsilon
        act = np.where(explore, rng.integers(0, n_actions, n), greedy)
        obs, rewards, _, _, infos = env.step({names[k]: int(act[k]) for k in np.nonzero(acting)[0]})
        s1 = np.array([obs[a] for a in names])
        r = np.array([rewards[a] for a in names])
        k, a = rows[acting], act[acting]
        target = r[k] + gamma * q[k, s1[k]].max(axis=1)
        q[k, s[k], a] += alpha * (target - q[k, s[k], a])
    return env.collisions_per_distance()


def paper_sarsa(env, seed: int, approach: str) -> float:
    """The paper's learners (Algorithm 4, with their own look-ahead on the raw scan)."""
    obs, infos = env.reset(seed=seed)
    cfg = env.world.config
    conf = LearnerConfig(approach=approach, wait_enabled=cfg.wait_enabled)
    learners = {a: build_learner(cfg.to_dict(), conf, int(a[6:])) for a in env.agents}
    while env.agents:
        deciding = [a for a in env.agents if not infos[a]["frozen"]]
        obs, _, _, _, infos = env.step({a: learners[a].step(*infos[a]["scan"]).action for a in deciding})
    return env.collisions_per_distance()


def random_policy(env, seed: int) -> float:
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    while env.agents:
        obs, _, _, _, infos = env.step(
            {a: int(rng.integers(0, 4)) for a in env.agents if not infos[a]["frozen"]}
        )
    return env.collisions_per_distance()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--approach", choices=("angle-distance", "cardinal"), default="angle-distance")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated seconds (125 ticks each)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--agents", type=int, default=20)
    p.add_argument("--obstacles", type=int, default=200)
    p.add_argument("--epsilon", type=float, default=0.038)
    p.add_argument("--alpha", type=float, default=1.0)
    p.add_argument("--gamma", type=float, default=0.8)
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    a = p.parse_args(argv)
    if a.seconds <= 0 or a.agents < 1 or a.obstacles < 0 or not 0 <= a.epsilon <= 1:
        p.error("--seconds and --agents must be positive, --obstacles at least 0, --epsilon in [0, 1]")
    ticks = round(a.seconds * 125)

    def env(**extra):
        return parallel_env(
            approach=a.approach, agents=a.agents, obstacles=a.obstacles, max_cycles=ticks, **extra
        )

    out = {"approach": a.approach, "seed": a.seed, "seconds": a.seconds, "agents": a.agents}
    for name, run in (
        (
            "q-learning (numpy, via ParallelEnv)",
            lambda: q_learning(env(), a.seed, a.epsilon, a.alpha, a.gamma),
        ),
        (
            "sarsa (the paper's, via ParallelEnv)",
            lambda: paper_sarsa(env(scan_in_info=True), a.seed, a.approach),
        ),
        ("random policy", lambda: random_policy(env(), a.seed)),
    ):
        t0 = time.perf_counter()
        out[name] = round(run(), 6)
        if not a.json:
            print(
                f"{name:38s} {out[name]:.4f} collisions per px   ({time.perf_counter() - t0:.1f} s)",
                flush=True,
            )
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
