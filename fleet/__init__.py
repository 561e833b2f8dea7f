"""fleet: autonomous mobile agents learning obstacle avoidance with tabular SARSA, one onboard
computer per agent, over Eclipse Zenoh.

The packages, and what each may import (a tree: nothing imports back up):

- ``fleet.wire``: the contract every process speaks (keys, messages, configs, errors,
  transport); it imports only ``fleet.runtime``;
- ``fleet.world``, ``fleet.agent``, ``fleet.monitor``: the world, the onboard learner and the
  metrics, side by side on the wire; ``fleet.host`` (learner hosts) stands on ``fleet.agent``;
- ``fleet.cli``: the command line and the runners, on top of all of them.

This module imports nothing, so that the lean agent process pays nothing for it.
"""

__version__ = "0.3.0"
