"""fleet: autonomous mobile agents learning obstacle avoidance with tabular SARSA, one onboard
computer per agent, over Eclipse Zenoh.

Its rooms are subpackages, each in a folder of its own at the top of the repository:
``fleet.wire`` (the contract), ``fleet.world``, ``fleet.agent``, ``fleet.host``,
``fleet.monitor``, ``fleet.mediator``, ``fleet.env``, the runners in ``fleet.run``, the
experiments in ``fleet.lab`` and the commands in ``fleet.cli``. docs/architecture.md says
what each holds and may import (tests/test_layout.py holds the code to it).

This module imports nothing, so that the lean agent process pays nothing for it.
"""

__version__ = "0.3.0"
