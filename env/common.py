"""What fleet.env's environments share: ``render`` and ``close`` of an env over one World."""

from __future__ import annotations

from fleet.world.render import draw_world

__all__ = [
    "RendersWorld",
]


class RendersWorld:
    """``render()``: the world as an RGB array (``render_mode="rgb_array"``, at ``render_scale``),
    None otherwise or before ``reset``; ``close()``: nothing to release. A mixin, first among
    the bases (before ParallelEnv or gymnasium.Env, whose own ``render`` it replaces)."""

    world = None
    render_mode: str | None = None
    render_scale: float = 0.5

    def render(self):
        if self.render_mode != "rgb_array" or self.world is None:
            return None
        return draw_world(self.world, self.render_scale)

    def close(self) -> None:
        pass
