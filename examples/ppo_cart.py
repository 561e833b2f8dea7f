"""Train PPO (Stable-Baselines3) on one cart of fleet's world and compare its collisions per
pixel travelled with a random cart's, on the same worlds (the other carts run the paper's SARSA
in both). The cart sees the flat raw observation (its 8 nearest objects: bearing, distance) and
is rewarded per tick (docs/learners.md: rewards scaled to about [-1, 1], a Wait's ticks counted).

By default the cart has no Wait (``wait=False``: the paper's section 5 setting, where agents only
turn or keep going): with Wait, PPO learned to stand still (20,000 decisions: 0 px travelled in
3 x 3,000 test decisions, reward near the maximum), a policy collisions per px cannot judge
(``--wait`` shows it). A figure is null where the cart travelled 0 px.

    pip install 'fleet[rl,train]'                   # Stable-Baselines3 (and PyTorch)
    python examples/ppo_cart.py                      # 20,000 decisions of training, 3 test episodes
    python examples/ppo_cart.py --steps 50000 --approach cardinal --json

Nothing here is tuned: PPO's defaults, the env's defaults.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import gymnasium
import numpy as np

import fleet.env  # noqa: F401 - registers fleet/Cart-v0


def episode(env, policy, seed: int) -> dict:
    """One episode of the cart under ``policy(obs) -> action``: its own collisions per px (None
    if it did not move)."""
    obs, _ = env.reset(seed=seed)
    cart = env.unwrapped
    where = []  # the cart's positions, to tell exploring from circling in place
    done = False
    decisions = 0
    actions = [0, 0, 0, 0]
    while not done:
        a = policy(obs)
        actions[a] += 1
        obs, _, term, trunc, _ = env.step(a)
        w = cart.par.world
        where.append(w.pos[w._slot[cart.cart]].tolist())
        decisions += 1
        done = term or trunc
    t = cart.totals
    cpd = t["collisions"] / t["distance"] if t["distance"] > 0 else None
    xs, ys = [p[0] for p in where], [p[1] for p in where]
    return {
        "seed": seed,
        "decisions": decisions,
        "collisions_per_px": cpd,
        **t,
        "actions": actions,
        "box_px": [round(max(xs) - min(xs), 1), round(max(ys) - min(ys), 1)],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--approach", choices=["angle-distance", "cardinal"], default="angle-distance")
    ap.add_argument("--steps", type=int, default=20_000, help="decisions of training")
    ap.add_argument("--eval-episodes", type=int, default=3)
    ap.add_argument("--episode-steps", type=int, default=3000, help="decisions an episode lasts")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--wait", action="store_true", help="give the cart (and the others) the Wait action")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.steps < 1 or a.eval_episodes < 1 or a.episode_steps < 1:
        ap.error("--steps, --eval-episodes and --episode-steps must be at least 1")
    try:
        from stable_baselines3 import PPO
    except ImportError:
        sys.stderr.write("ppo_cart: needs Stable-Baselines3: pip install 'fleet[rl,train]'\n")
        return 2

    def make():
        return gymnasium.make(
            "fleet/Cart-v0",
            approach=a.approach,
            observation="raw",
            wait=a.wait,
            max_episode_steps=a.episode_steps,
        )

    train_env = make()
    t0 = time.perf_counter()
    model = PPO("MlpPolicy", train_env, seed=a.seed, verbose=0)
    model.learn(total_timesteps=a.steps)
    train_s = time.perf_counter() - t0
    test = make()
    seeds = [10_000 + a.seed * 100 + k for k in range(a.eval_episodes)]  # worlds the training never saw
    rng = np.random.default_rng(a.seed)
    ppo = [episode(test, lambda o: int(model.predict(o, deterministic=True)[0]), s) for s in seeds]
    rnd = [episode(test, lambda o: int(rng.integers(0, 4)), s) for s in seeds]

    def summary(runs):
        moved = [r["collisions_per_px"] for r in runs if r["collisions_per_px"] is not None]
        return {
            "collisions_per_px": statistics.fmean(moved) if len(moved) == len(runs) else None,
            "distance": statistics.fmean(r["distance"] for r in runs),
            "episodes": runs,
        }

    out = {
        "approach": a.approach,
        "wait": a.wait,
        "steps": a.steps,
        "train_seconds": round(train_s, 1),
        "ppo": summary(ppo),
        "random": summary(rnd),
    }
    p, r = out["ppo"]["collisions_per_px"], out["random"]["collisions_per_px"]
    out["ppo_over_random"] = round(p / r, 3) if p is not None and r else None
    if a.json:
        print(json.dumps(out))
    else:

        def text(v):
            return "n/a (it did not move)" if v is None else f"{v:.4f}"

        print(
            f"PPO ({a.steps:,} decisions of training, {train_s:.0f} s): {text(p)} collisions per px, "
            f"{out['ppo']['distance']:.0f} px an episode; random: {text(r)}, "
            f"{out['random']['distance']:.0f} px; "
            f"PPO / random = {out['ppo_over_random']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
