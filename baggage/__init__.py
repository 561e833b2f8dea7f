"""Baggage handling: a scenario's stations, bags and routes, which a world with a scenario holds.

- ``lanes``: the lanes as a route graph, and the route server that tells a cart its next
  waypoint (the fleet manager's routes);
- ``tasks``: bags and the carts that carry them (arrivals, the award, pick-up, drop, calls);
- ``cargo``: the two together, stepped with the world (``World`` holds one);
- ``ghosts``: the layout's free-flow limit (carts that follow the routes through one another).

Pure and I/O-free; the scenario file's format and checks are the contract's
(``fleet.wire.scenario``), what a scenario means for bags and routes is this room's.
"""
