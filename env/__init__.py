"""fleet.env: fleet's world for the RL ecosystem (the optional extra ``fleet[rl]``).

- ``parallel_env(**options)``: a PettingZoo ``ParallelEnv`` over the same World and encoders as
  `fleet run` (``fleet.env.parallel``); ``env(**options)``: the same as an AEC env
  (``parallel_to_aec``);
- ``gymnasium.make("fleet/Cart-v0", ...)``: one cart learns, the others run their own SARSA
  (``fleet.env.cart``), registered when this package is imported;
- ``gymnasium.make("fleet/Baggage-v0", scenario="hall", ...)``: one cart of a baggage scenario
  learns to carry bags, the others are the reactive baseline (``fleet.env.baggage``);
- ``baggage_parallel_env(scenario="hall", carts=8, ...)``: every cart of it as a PettingZoo
  ``ParallelEnv``, the same observations and rewards (``fleet.env.baggage_parallel``).

Observations, rewards, the Wait action's freeze and every option are documented in
``fleet.env.parallel``; docs/learners.md shows how to put another learner on them.
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as e:  # pragma: no cover - the extra is not installed
    raise ImportError(f"fleet.env needs the rl extra: pip install 'fleet[rl]' ({e})") from None


def parallel_env(**options):
    """The PettingZoo ParallelEnv (fleet.env.parallel.FleetParallelEnv)."""
    from fleet.env.parallel import FleetParallelEnv  # lazy: an optional extra

    return FleetParallelEnv(**options)


def baggage_parallel_env(**options):
    """Every cart of a baggage scenario as a PettingZoo ParallelEnv (fleet.env.baggage_parallel)."""
    from fleet.env.baggage_parallel import BaggageParallelEnv  # lazy: an optional extra

    return BaggageParallelEnv(**options)


def env(**options):
    """The same environment through PettingZoo's AEC API."""
    from pettingzoo.utils.conversions import parallel_to_aec  # lazy: an optional extra

    return parallel_to_aec(parallel_env(**options))


if "fleet/Cart-v0" not in gymnasium.registry:
    # 3,000 decisions: about 4 minutes of simulated time at the paper's speed (a Wait spans 10 ticks)
    gymnasium.register(id="fleet/Cart-v0", entry_point="fleet.env.cart:CartEnv", max_episode_steps=3000)
if "fleet/Baggage-v0" not in gymnasium.registry:
    gymnasium.register(
        id="fleet/Baggage-v0", entry_point="fleet.env.baggage:BaggageEnv", max_episode_steps=3000
    )
