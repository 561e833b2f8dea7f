"""The world: the simulator (pure numpy) and the world process that serves it over Zenoh."""
