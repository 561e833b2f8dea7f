"""The world view as an RGB image, drawn with numpy alone (no display, no browser, no pygame).

The same picture as the dashboard's world view: obstacles as discs (the border in grey), agents
as squares of their colour turned to their heading, with a heading line, a red outline while
they collide, an orange one while stuck and a purple one while deadlocked (fleet.world.jams), and
their trails. Environments' ``render()`` and `fleet video` use it. Pure.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BACKGROUND",
    "BORDER",
    "COLLIDING",
    "DEADLOCKED",
    "DROPOFF",
    "HEADING",
    "HEAT_CELL",
    "HEAT_COLLIDE",
    "HEAT_WAIT",
    "Heat",
    "OBSTACLE",
    "PICKUP",
    "STUCK",
    "draw",
    "draw_agents",
    "draw_lines",
    "draw_obstacles",
    "draw_stations",
    "draw_text",
    "draw_world",
]

BACKGROUND = (255, 255, 255)
OBSTACLE = (34, 34, 34)
BORDER = (138, 148, 166)
COLLIDING = (221, 0, 0)
HEADING = (0, 0, 0)
#: A stuck cart's outline and a deadlocked one's (a snapshot's ``jam``: fleet.world.jams)
STUCK, DEADLOCKED = (217, 119, 6), (130, 80, 223)


def _rgb(colour: str) -> tuple[int, int, int]:
    try:
        return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)
    except (ValueError, TypeError, IndexError):
        return 128, 128, 128


def draw(
    size: tuple[float, float],
    obstacles: dict,
    agents: dict,
    scale: float = 1.0,
    trails: dict | None = None,
    agent_size: float = 10.0,
    background: np.ndarray | None = None,
) -> np.ndarray:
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


def draw_agents(
    img: np.ndarray, agents: dict, scale: float = 1.0, trails: dict | None = None, agent_size: float = 10.0
) -> None:
    """Draw the agents (and their trails) onto ``img``; every line of a frame in one pass."""
    if trails:
        ps, qs, cs = [], [], []
        for aid, colour in zip(agents.get("id", []), agents.get("colour", [])):
            pts = np.asarray(trails.get(aid, trails.get(str(aid), [])), dtype=float).reshape(-1, 2) * scale
            if len(pts) < 2:
                continue
            p, q = pts[:-1], pts[1:]
            d = q - p
            keep = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < (50 * scale) ** 2  # (a jump is a respawn: no line)
            ps.append(p[keep])
            qs.append(q[keep])
            cs.append(np.repeat([np.array(_rgb(colour)) * 0.45 + 255 * 0.55], keep.sum(), axis=0))
        if ps:
            draw_lines(img, np.concatenate(ps), np.concatenate(qs), np.concatenate(cs).astype(np.uint8))
    half = agent_size / 2 * scale
    xy = np.asarray(agents.get("xy", []), dtype=float).reshape(-1, 2) * scale
    th = np.radians(np.asarray(agents.get("heading", []), dtype=float))
    colliding = agents.get("colliding", [False] * len(xy))
    jam = agents.get("jam") or [0] * len(xy)
    for i, (x, y) in enumerate(xy):
        if jam[i]:  # stuck or deadlocked: a wider outline of its own colour
            _square(img, x, y, half + 4 * scale, th[i], DEADLOCKED if jam[i] == 2 else STUCK)
        if colliding[i]:
            _square(img, x, y, half + 2 * scale, th[i], COLLIDING)
        _square(img, x, y, half, th[i], _rgb(agents["colour"][i]))
    if len(xy):
        tip = xy + 12 * scale * np.column_stack([np.cos(th), np.sin(th)])
        draw_lines(img, xy, tip, np.repeat([HEADING], len(xy), axis=0).astype(np.uint8))


PICKUP, DROPOFF = (45, 164, 78), (219, 109, 40)
#: The heatmap's cell (px) and colours: where carts collided (red) and waited (blue).
HEAT_CELL = 20
HEAT_COLLIDE, HEAT_WAIT = (207, 34, 46), (31, 111, 235)


def draw_stations(img: np.ndarray, cargo: dict, scale: float = 1.0) -> None:
    """A scenario's stations (a snapshot's ``cargo``), as the dashboard draws them: squares of
    their radius, pickups green and dropoffs orange, tinted inside."""
    st = cargo.get("stations") or {}
    for (x, y), r, role in zip(st.get("xy", []), st.get("r", []), st.get("role", [])):
        colour = np.array(PICKUP if role == "pickup" else DROPOFF, dtype=float)
        i0, i1, j0, j1 = _box(img, (x - r) * scale, (y - r) * scale, (x + r) * scale, (y + r) * scale)
        if i0 >= i1 or j0 >= j1:
            continue
        inner = img[i0:i1, j0:j1].astype(float)
        img[i0:i1, j0:j1] = (inner * 0.75 + colour * 0.25).astype(np.uint8)
        for a, b in ((i0, j0), (i1 - 1, j0)):
            img[a, j0:j1] = colour
        img[i0:i1, j0] = colour
        img[i0:i1, j1 - 1] = colour


class Heat:
    """Where carts collided and waited, counted per HEAT_CELL cell at each frame shown."""

    def __init__(self, size) -> None:
        self.cols, self.rows = (max(1, int(np.ceil(v / HEAT_CELL))) for v in size)
        self.collide = np.zeros((self.rows, self.cols))
        self.wait = np.zeros((self.rows, self.cols))

    def count(self, agents: dict) -> None:
        xy = np.asarray(agents.get("xy", []), dtype=float).reshape(-1, 2)
        if not len(xy):
            return
        cell = np.floor(xy / HEAT_CELL).astype(np.int64)
        ok = (cell[:, 0] >= 0) & (cell[:, 1] >= 0) & (cell[:, 0] < self.cols) & (cell[:, 1] < self.rows)
        col = np.asarray(agents.get("colliding", [False] * len(xy)), dtype=bool)
        wait = np.asarray(agents.get("waiting", [False] * len(xy)), dtype=bool) & ~col
        for mask, grid in ((ok & col, self.collide), (ok & wait, self.wait)):
            np.add.at(grid, (cell[mask, 1], cell[mask, 0]), 1.0)

    def draw(self, img: np.ndarray, scale: float = 1.0) -> None:
        for grid, colour in ((self.wait, HEAT_WAIT), (self.collide, HEAT_COLLIDE)):
            top = grid.max()
            if top <= 0:
                continue
            for r, c in zip(*np.nonzero(grid)):
                a = 0.15 + 0.55 * grid[r, c] / top
                i0, i1, j0, j1 = _box(
                    img,
                    c * HEAT_CELL * scale,
                    r * HEAT_CELL * scale,
                    (c + 1) * HEAT_CELL * scale - 1,
                    (r + 1) * HEAT_CELL * scale - 1,
                )
                if i0 < i1 and j0 < j1:
                    part = img[i0:i1, j0:j1].astype(float)
                    img[i0:i1, j0:j1] = (part * (1 - a) + np.array(colour, dtype=float) * a).astype(np.uint8)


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
    u, v = dx * c + dy * s, -dx * s + dy * c  # into the square's own frame
    img[i0:i1, j0:j1][(np.abs(u) <= half) & (np.abs(v) <= half)] = colour


def draw_lines(img, p, q, colours):
    """Segments p[k] -> q[k] in colours[k], one pixel a step along the longer axis, all at once."""
    n = np.maximum(np.abs(q[:, 0] - p[:, 0]), np.abs(q[:, 1] - p[:, 1])).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(p)), n)
    k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    t = k / np.maximum(n - 1, 1)[seg]
    xs = (p[seg, 0] + (q[seg, 0] - p[seg, 0]) * t).astype(np.int64)
    ys = (p[seg, 1] + (q[seg, 1] - p[seg, 1]) * t).astype(np.int64)
    ok = (xs >= 0) & (xs < img.shape[1]) & (ys >= 0) & (ys < img.shape[0])
    img[ys[ok], xs[ok]] = colours[seg[ok]]


#: A 3x5 pixel font for the video's time stamp: each glyph five rows of three bits.
_GLYPHS = {
    "0": (7, 5, 5, 5, 7),
    "1": (2, 6, 2, 2, 7),
    "2": (7, 1, 7, 4, 7),
    "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1),
    "5": (7, 4, 7, 1, 7),
    "6": (7, 4, 7, 5, 7),
    "7": (7, 1, 1, 1, 1),
    "8": (7, 5, 7, 5, 7),
    "9": (7, 5, 7, 1, 7),
    ".": (0, 0, 0, 0, 2),
    "s": (0, 7, 6, 3, 7),
    "t": (2, 7, 2, 2, 3),
    "=": (0, 7, 0, 7, 0),
    " ": (0, 0, 0, 0, 0),
    ":": (0, 2, 0, 2, 0),
    "x": (0, 5, 2, 5, 0),
    "b": (4, 4, 7, 5, 7),
    "/": (1, 1, 2, 4, 4),
    "c": (0, 7, 4, 4, 7),
    "d": (1, 1, 7, 5, 7),
    "k": (4, 5, 6, 5, 5),
    "l": (6, 2, 2, 2, 7),
}


def draw_text(img: np.ndarray, text: str, x: int, y: int, px: int = 2, colour=(0, 0, 0)) -> None:
    """``text`` (digits and ``t=.s: xb/cdkl``) at (x, y), each font pixel ``px`` image pixels, on a
    white box (readable over the world)."""
    w, h = len(text) * 4 * px + px, 7 * px
    img[max(0, y - px) : y + h - px, max(0, x - px) : x + w] = BACKGROUND
    for i, ch in enumerate(text):
        for row, bits in enumerate(_GLYPHS.get(ch, _GLYPHS[" "])):
            for col in range(3):
                if bits >> (2 - col) & 1:
                    y0, x0 = y + row * px, x + (i * 4 + col) * px
                    img[y0 : y0 + px, x0 : x0 + px] = colour
