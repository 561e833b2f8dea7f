"""The world view as an RGB image, drawn with numpy alone (no display, no browser, no pygame).

The same picture as the dashboard's world view: obstacles as discs (the border in grey), agents
as squares of their colour turned to their heading, with a heading line, a red outline while
they collide, and their trails. Environments' ``render()`` and `fleet video` use it. Pure.
"""

from __future__ import annotations

import numpy as np

BACKGROUND = (255, 255, 255)
OBSTACLE = (34, 34, 34)
BORDER = (138, 148, 166)
COLLIDING = (221, 0, 0)
HEADING = (0, 0, 0)


def _rgb(colour: str) -> tuple[int, int, int]:
    try:
        return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)
    except (ValueError, TypeError, IndexError):
        return 128, 128, 128


def draw(size: tuple[float, float], obstacles: dict, agents: dict, scale: float = 1.0,
         trails: dict | None = None, agent_size: float = 10.0, background: np.ndarray | None = None) -> np.ndarray:
    """An image (height, width, 3) of uint8 from plain data: ``obstacles`` {xy, r, border} and
    ``agents`` {id, xy, heading (degrees), colour, colliding} as a world snapshot holds them.
    ``background``: the obstacles already drawn (``draw_obstacles``), for frame after frame."""
    img = (background if background is not None else draw_obstacles(size, obstacles, scale)).copy()
    draw_agents(img, agents, scale, trails, agent_size)
    return img


def draw_obstacles(size: tuple[float, float], obstacles: dict, scale: float = 1.0) -> np.ndarray:
    """The empty world with its obstacles: the background every frame of it shares."""
    w, h = max(1, int(round(size[0] * scale))), max(1, int(round(size[1] * scale)))
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    xy = np.asarray(obstacles.get("xy", []), dtype=float).reshape(-1, 2) * scale
    rs = np.asarray(obstacles.get("r", []), dtype=float) * scale
    border = list(obstacles.get("border", [False] * len(rs)))
    for (cx, cy), r, b in zip(xy, rs, border):
        _disc(img, cx, cy, max(r, 0.5), BORDER if b else OBSTACLE)
    return img


def draw_agents(img: np.ndarray, agents: dict, scale: float = 1.0, trails: dict | None = None,
                agent_size: float = 10.0) -> None:
    """Draw the agents (and their trails) onto ``img``."""
    if trails:
        for aid, colour in zip(agents.get("id", []), agents.get("colour", [])):
            pts = np.asarray(trails.get(aid, trails.get(str(aid), [])), dtype=float).reshape(-1, 2) * scale
            c = tuple((np.array(_rgb(colour)) * 0.45 + 255 * 0.55).astype(int))
            for p, q in zip(pts[:-1], pts[1:]):
                if np.hypot(*(q - p)) < 50 * scale:   # (a jump is a respawn: no line across)
                    _line(img, p, q, c)
    half = agent_size / 2 * scale
    for i, (x, y) in enumerate(np.asarray(agents.get("xy", []), dtype=float).reshape(-1, 2) * scale):
        th = np.radians(float(agents["heading"][i]))
        colliding = bool(agents.get("colliding", [False] * (i + 1))[i])
        if colliding:
            _square(img, x, y, half + 2 * scale, th, COLLIDING)
        _square(img, x, y, half, th, _rgb(agents["colour"][i]))
        _line(img, (x, y), (x + 12 * scale * np.cos(th), y + 12 * scale * np.sin(th)), HEADING)


def draw_world(world, scale: float = 1.0, trails: dict | None = None) -> np.ndarray:
    """The image of a World as it is now."""
    snap = world.snapshot()
    return draw(snap["size"], snap["obstacles"], snap["agents"], scale, trails, world.config.agent_size)


def _box(img, x0, y0, x1, y1):
    h, w = img.shape[:2]
    i0, i1 = max(0, int(np.floor(y0))), min(h, int(np.ceil(y1)) + 1)
    j0, j1 = max(0, int(np.floor(x0))), min(w, int(np.ceil(x1)) + 1)
    return i0, i1, j0, j1


def _disc(img, cx, cy, r, colour):
    i0, i1, j0, j1 = _box(img, cx - r, cy - r, cx + r, cy + r)
    if i0 >= i1 or j0 >= j1:
        return
    yy, xx = np.mgrid[i0:i1, j0:j1]
    mask = (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= r * r
    img[i0:i1, j0:j1][mask] = colour


def _square(img, cx, cy, half, theta, colour):
    reach = half * 1.4143
    i0, i1, j0, j1 = _box(img, cx - reach, cy - reach, cx + reach, cy + reach)
    if i0 >= i1 or j0 >= j1:
        return
    yy, xx = np.mgrid[i0:i1, j0:j1]
    dx, dy = xx + 0.5 - cx, yy + 0.5 - cy
    c, s = np.cos(theta), np.sin(theta)
    u, v = dx * c + dy * s, -dx * s + dy * c   # into the square's own frame
    img[i0:i1, j0:j1][(np.abs(u) <= half) & (np.abs(v) <= half)] = colour


def _line(img, p, q, colour):
    n = int(max(abs(q[0] - p[0]), abs(q[1] - p[1]))) + 1
    xs = np.linspace(p[0], q[0], n).astype(int)
    ys = np.linspace(p[1], q[1], n).astype(int)
    ok = (xs >= 0) & (xs < img.shape[1]) & (ys >= 0) & (ys < img.shape[0])
    img[ys[ok], xs[ok]] = colour
