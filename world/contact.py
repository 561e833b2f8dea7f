"""Contact physics: carts that cannot pass through obstacles, walls, the border or one another
(issue 47's ``contact = "block"``). Pure and I/O-free (numpy only): the world proposes every
cart's move and this module says which moves stand; World.step applies them.

The rule
--------
**Shapes.** A cart is a disc of radius r = agent_size / 2 centred on its position; an obstacle
is a disc of its radius; a wall is a capsule, every point within its radius of its segment A-B
(so no cart passes between two discs of one wall: there are no gaps); the border is a solid
band ``border`` px thick inside each edge of the width x height rectangle (the border's discs'
radius: the band is four walls along the edges), so a cart stays inside while
border + r <= x <= width - (border + r), and the same for y. Two shapes overlap when the squared
distance between their centres (for a capsule, the point of its segment nearest the other
centre) is less than the square of the sum of their radii: touching is not overlapping.

**A tick.** All carts propose their moves at once: P their current positions, E where the
world's rotation then translation would take them (a cart that does not move proposes E = P).
The resolution:

1. *Static.* A move whose endpoint E overlaps an obstacle, a wall or the border's band is
   cancelled: the cart stays at P (it still turns: that is the world's business).
2. *Carts.* A fixed point. Each cart's position is Q = E while its move stands, P otherwise.
   Every cart whose move stands and whose E overlaps another cart's Q is cancelled, all such
   carts at once; repeat until a round cancels none. Cancelling only turns a Q from E back to
   P, so the set of cancelled carts only grows: at most n rounds (a queue behind a blocked
   leader takes one round per cart).

Each round compares all carts at once and only ORs the comparisons, so the result does not
depend on the order of the carts: permuting them permutes the result, bit for bit. If no two
carts overlapped at P, none overlaps after the tick: a pair both at E was compared, a pair one
at E and one at P was compared, and a pair both at P did not overlap before.

**No passing.** Only endpoints are compared, so each step (|E - P|) must be shorter than a
cart's diameter 2r (``check_step``; ``settle`` raises ValueError otherwise). Then nothing passes
through anything in one step: relative to another cart, a cart moves at most 2 * step < 4r,
less than the 4r its relative path needs to cross the other's centre from one touching
position to another; crossing an obstacle's centre takes 2 (r + r_o) > 2r, and crossing a
wall's segment 2 (r + r_w). So two carts facing each other in a corridor one cart wide cannot
swap: their centres stay on one line and each stays in the other's way. (Within a step two
discs may graze: the world is discrete, the rule holds where the carts stand at each tick.)

**Arithmetic.** Only + - * / in a fixed order and comparisons of squared distances: no square
root and no libm function on the path of the result (docs/protocol.md, "Arithmetic"). A disc
centred at c overlaps a cart at E when, with dx = E_x - c_x and dy = E_y - c_y,
dx * dx + dy * dy < (r + r_c) * (r + r_c). A segment's point nearest E is A + t (B - A), with
t = clamp(((E - A) . (B - A)) / |B - A|^2, 0, 1) and each dot product x * x' + y * y' (a
degenerate segment's is its A: an obstacle is the capsule A = B, to the same bits).

**Candidates.** Grids choose which pairs are compared; the comparisons alone decide, so the
result is the one of comparing every pair. Carts: a grid over P whose cells are D + 2 s wide (D
the diameter, s the tick's longest step), so two carts that can meet lie in each other's 3x3
cells; the carts are sorted by cell and each looks its neighbourhood up in the sorted keys
(searchsorted, no Python loop over carts). Obstacles and walls: a grid built once in the
constructor (a new Contact when they change), each shape listed in every cell that its shape
grown by r reaches, so a cart looks up its endpoint's cell only.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

__all__ = ["Contact", "Settlement", "check_step", "segment_d2"]

#: Cell coordinates are clipped to +-_LIMIT, so a cell's key x * _ROW + y is one integer, and the
#: cells beside (x, y) in its column are the keys one less and one more.
_LIMIT, _ROW = 2**28, 2**30
#: Grid cells and reaches are widened by this factor, so rounding never hides a pair.
_WIDEN = 1.0 + 1.0 / (1 << 20)
#: Below this many carts, every pair is a candidate (cheaper than a grid).
SMALL_FLEET = 48
#: A wall is listed in the static grid piece by piece, each piece at most this many cells long.
_PIECE_CELLS = 4
#: The static grid has at most this many cells (larger cells otherwise).
_MAX_CELLS = 1 << 21


def check_step(step: float, agent_radius: float) -> None:
    """Raise ValueError unless a step of ``step`` px is shorter than a cart's diameter: the
    condition under which no cart passes through another cart, an obstacle or a wall."""
    if not (0.0 <= step < 2.0 * agent_radius):
        raise ValueError(
            f"a step of {step:g} px is not shorter than a cart's diameter ({2.0 * agent_radius:g} px): "
            "carts could pass through one another and through walls"
        )


def segment_d2(px, py, ax, ay, bx, by) -> np.ndarray:
    """Squared distance from points (px, py) to segments A-B, elementwise (numpy broadcasting):
    t = clamp(((P - A) . (B - A)) / |B - A|^2, 0, 1), nearest point A + t (B - A); a
    degenerate segment's nearest point is its A."""
    ux, uy = np.subtract(bx, ax), np.subtract(by, ay)
    l2 = ux * ux + uy * uy
    wx, wy = np.subtract(px, ax), np.subtract(py, ay)
    dot = wx * ux + wy * uy
    t = np.divide(dot, l2, out=np.zeros(np.broadcast(dot, l2).shape), where=l2 > 0)
    np.clip(t, 0.0, 1.0, out=t)
    dx = px - (ax + t * ux)
    dy = py - (ay + t * uy)
    return dx * dx + dy * dy


def _keys(p: np.ndarray, cell: float) -> np.ndarray:
    """The key x * _ROW + y of each point's cell (x, y) in a grid of cells ``cell`` wide."""
    q = np.minimum(np.maximum(np.floor(p / cell), -_LIMIT), _LIMIT).astype(np.int64)
    return q[:, 0] * _ROW + q[:, 1]


def _ragged(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flatten the ranges [starts[i], starts[i] + counts[i]): (i of each element, element).
    Most ranges of a sparse grid are empty: only the others are expanded."""
    full = counts.nonzero()[0]
    counts = counts[full]
    row = np.repeat(full, counts)
    first = np.cumsum(counts) - counts
    return row, np.repeat(starts[full] - first, counts) + np.arange(len(row))


def _near(q: np.ndarray, p: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs (a, b): every point p[b] that may lie closer than ``reach`` to q[a],
    those of the 3x3 cells around q[a]'s (cells ``reach`` widened wide), and more: the points
    sorted by cell, and in each of the three columns the three cells as one range of keys."""
    cell = reach * _WIDEN
    key = _keys(p, cell)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    kq = _keys(q, cell)
    starts, counts = [], []
    for dx in (-_ROW, 0, _ROW):
        lo = np.searchsorted(sk, kq + (dx - 1), "left")
        starts.append(lo)
        counts.append(np.searchsorted(sk, kq + (dx + 1), "right") - lo)
    row, idx = _ragged(np.concatenate(starts), np.concatenate(counts))
    return row % len(q), order[idx]


@functools.lru_cache(maxsize=SMALL_FLEET)
def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (i, j), i < j, of n carts; read-only."""
    i, j = (v.astype(np.int64) for v in np.triu_indices(n, 1))
    i.flags.writeable = j.flags.writeable = False
    return i, j


def _cart_pairs(p: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs (a, b), each unordered pair once, of carts that may lie closer than
    ``reach``: every pair in a small fleet; else the carts sorted by cell, each paired with
    those after it in its own cell and the next cell of its column (one range of the sorted
    keys), and with the three cells beside it in the next column (another), so that each pair
    of neighbouring cells is looked at once."""
    n = len(p)
    if n < SMALL_FLEET:
        return _all_pairs(n)
    key = _keys(p, reach * _WIDEN)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    at = np.arange(n)
    # each range's ends, searched with needles sorted as the keys are (searchsorted's fast case)
    hi0 = np.searchsorted(sk, sk + 1, "right")
    lo1 = np.searchsorted(sk, sk + (_ROW - 1), "left")
    hi1 = np.searchsorted(sk, sk + (_ROW + 1), "right")
    row, idx = _ragged(np.concatenate([at + 1, lo1]), np.concatenate([hi0 - at - 1, hi1 - lo1]))
    return order[row % n], order[idx]


class _Shapes:
    """Capsules (a disc is the capsule A = B) in a dense uniform grid, for discs of radius
    ``grow``: each capsule is listed in every cell its shape grown by ``grow`` reaches (by the
    boxes of its pieces, each at most _PIECE_CELLS cells long), so a disc centred in a cell need
    only be compared with that cell's list. The grid covers the listed cells' box and a ring of
    empty cells round it; a point outside is clamped onto the ring."""

    def __init__(self, a: np.ndarray, b: np.ndarray, r: np.ndarray, grow: float) -> None:
        self.ax, self.ay, self.bx, self.by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
        #: whether any capsule is a segment (else every one is a disc: the nearest point is A)
        self.segments = bool((a != b).any())
        #: a disc of radius ``grow`` overlaps capsule k below this squared distance
        self.reach2 = (r + grow) * (r + grow)
        self.n = len(r)
        if not self.n:
            return
        cell = max(2.0 * (grow + float(np.median(r))), 1.0)
        while True:
            cx, cy, items = self._listed(r, grow, cell)
            x0, y0 = int(cx.min()) - 1, int(cy.min()) - 1
            gx, gy = int(cx.max()) - x0 + 2, int(cy.max()) - y0 + 2
            if gx * gy <= _MAX_CELLS:
                break
            cell *= 1.1 * float(np.sqrt(gx * gy / _MAX_CELLS))
        self.cell = cell
        flat = (cx - x0) * gy + (cy - y0)
        order = np.lexsort((items, flat))
        flat, items = flat[order], items[order]
        # each (cell, capsule) once (two pieces of one capsule may reach one cell)
        once = np.ones(len(flat), bool)
        once[1:] = (flat[1:] != flat[:-1]) | (items[1:] != items[:-1])
        flat, self.items = flat[once], items[once]
        self.count = np.bincount(flat, minlength=gx * gy)
        self.start = np.cumsum(self.count) - self.count
        self.lo, self.hi = np.array([x0, y0], float), np.array([x0 + gx - 1, y0 + gy - 1], float)
        self.gy, self.base = gy, x0 * gy + y0

    def _listed(self, r: np.ndarray, grow: float, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(cell x, cell y, capsule) of every cell each capsule's grown pieces' boxes reach."""
        ux, uy = self.bx - self.ax, self.by - self.ay
        length = np.sqrt(ux * ux + uy * uy)
        pieces = np.maximum(1, np.ceil(length / (_PIECE_CELLS * cell))).astype(np.int64)
        item, k = _ragged(np.zeros(self.n, np.int64), pieces)
        f0, f1 = k / pieces[item], (k + 1) / pieces[item]
        x0, x1 = self.ax[item] + f0 * ux[item], self.ax[item] + f1 * ux[item]
        y0, y1 = self.ay[item] + f0 * uy[item], self.ay[item] + f1 * uy[item]
        m = (r[item] + grow) * _WIDEN + cell * 1e-9
        c0x = np.floor((np.minimum(x0, x1) - m) / cell).astype(np.int64)
        c1x = np.floor((np.maximum(x0, x1) + m) / cell).astype(np.int64)
        c0y = np.floor((np.minimum(y0, y1) - m) / cell).astype(np.int64)
        c1y = np.floor((np.maximum(y0, y1) + m) / cell).astype(np.int64)
        ny = c1y - c0y + 1
        piece, local = _ragged(np.zeros(len(item), np.int64), (c1x - c0x + 1) * ny)
        return c0x[piece] + local // ny[piece], c0y[piece] + local % ny[piece], item[piece]

    def hits(self, p: np.ndarray) -> np.ndarray:
        """The rows of ``p`` (m, 2) where a disc of radius ``grow`` overlaps a capsule (a row
        once per capsule it overlaps)."""
        if not self.n or not len(p):
            return np.zeros(0, np.int64)
        q = np.minimum(np.maximum(np.floor(p / self.cell), self.lo), self.hi).astype(np.int64)
        c = q[:, 0] * self.gy + (q[:, 1] - self.base)
        row, idx = _ragged(self.start[c], self.count[c])
        k = self.items[idx]
        x, y = p[row, 0], p[row, 1]
        if self.segments:
            d2 = segment_d2(x, y, self.ax[k], self.ay[k], self.bx[k], self.by[k])
        else:
            # discs only: their nearest point A + 0 (B - A) is A, the same bits in fewer steps
            dx, dy = x - self.ax[k], y - self.ay[k]
            d2 = dx * dx + dy * dy
        return row[d2 < self.reach2[k]]


@dataclass(eq=False)
class Settlement:
    """What ``Contact.resolve`` decided for one tick, by cart (the order of P and E)."""

    #: whether each cart ends at E (its move stands; a cart that did not move stands)
    stands: np.ndarray
    #: whether each cart proposed a move (E != P)
    moving: np.ndarray
    #: whether each cart's move was cancelled by an obstacle, a wall or the border
    static: np.ndarray
    #: cart pairs (src[k], dst[k]): src's move was cancelled because its E overlapped dst's
    #: position in the round that cancelled it
    src: np.ndarray
    dst: np.ndarray
    #: rounds of the fixed point that cancelled at least one cart
    rounds: int

    @property
    def blocked(self) -> np.ndarray:
        """Whether each cart proposed a move that was cancelled."""
        return self.moving & ~self.stands

    def positions(self, p: np.ndarray, e: np.ndarray) -> np.ndarray:
        """Where the carts end: E where the move stands, P elsewhere."""
        return np.where(self.stands[:, None], e, p)


class Contact:
    """The solid world of one tick's resolution: a cart radius, the obstacles, the walls and
    the border (fixed: make a new Contact when they change). See the module docstring.

    ``obstacles_xy`` (k, 2) and ``obstacles_r`` (k,) or one radius; ``walls_a`` and ``walls_b``
    (w, 2), a wall's two ends, and ``walls_r`` (w,) or one radius; ``border`` the band's
    thickness inside each edge of ``width`` x ``height``, or None for no border (carts may
    leave)."""

    def __init__(
        self,
        agent_radius: float,
        width: float,
        height: float,
        obstacles_xy=(),
        obstacles_r=(),
        walls_a=(),
        walls_b=(),
        walls_r=(),
        border: float | None = 0.0,
    ) -> None:
        self.r = float(agent_radius)
        if not (np.isfinite(self.r) and self.r > 0):
            raise ValueError(f"the cart radius must be positive and finite, got {agent_radius!r}")
        self.width, self.height = float(width), float(height)
        if border is not None and not (np.isfinite(border) and border >= 0):
            raise ValueError(f"the border must be a thickness >= 0 or None, got {border!r}")
        self.border = None if border is None else float(border)
        oxy = _points(obstacles_xy, "obstacles_xy")
        wa, wb = _points(walls_a, "walls_a"), _points(walls_b, "walls_b")
        if wa.shape != wb.shape:
            raise ValueError(
                f"walls_a and walls_b must have one end each per wall, got {wa.shape}, {wb.shape}"
            )
        orr, wr = _radii(obstacles_r, len(oxy), "obstacles_r"), _radii(walls_r, len(wa), "walls_r")
        #: obstacles first (A = B), then walls: a shape's index below n_obstacles is an obstacle
        self.n_obstacles, self.n_walls = len(oxy), len(wa)
        self._a = np.concatenate([oxy, wa])
        self._b = np.concatenate([oxy, wb])
        self._rs = np.concatenate([orr, wr])
        self._shapes = _Shapes(self._a, self._b, self._rs, self.r)
        #: the cart-cart threshold: (r + r)^2
        self._d2 = (self.r + self.r) * (self.r + self.r)
        self._bounds = self._bounds_of(self.r)

    # ------------------------------------------------------------------ the tick
    def settle(self, p, e) -> np.ndarray:
        """Which carts' moves stand (a bool array in the order of ``p``): ``resolve``'s ``stands``."""
        return self.resolve(p, e).stands

    def resolve(self, p, e) -> Settlement:
        """Settle one tick: ``p`` the carts' positions (n, 2), ``e`` their proposed ones (the
        rule in the module docstring). ValueError for a step not shorter than a cart's
        diameter, or positions that are not finite."""
        p, e = _points(p, "P"), _points(e, "E")
        if p.shape != e.shape:
            raise ValueError(f"P and E must have one position per cart, got {p.shape} and {e.shape}")
        n = len(p)
        d = e - p
        s2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        moving = (d[:, 0] != 0) | (d[:, 1] != 0)
        longest = float(s2.max(initial=0.0))
        if longest >= self._d2:
            check_step(float(np.sqrt(longest)), self.r)
        static = np.zeros(n, bool)
        mv = moving.nonzero()[0]
        if len(mv):
            static[mv[self._static_rows(e[mv], self.r, self._bounds, self._shapes)]] = True
        stands = ~static
        none = np.zeros(0, np.int64)
        if len(mv) == 0 or n < 2:
            return Settlement(stands, moving, static, none, none, 0)
        # candidate pairs over P: a pair that can meet is closer than D + 2 * the longest step;
        # each unordered pair gives the directed pairs (src, dst) of a mover src
        a, b = _cart_pairs(p, 2.0 * self.r + 2.0 * float(np.sqrt(longest)))
        src, dst = np.concatenate([a, b]), np.concatenate([b, a])
        keep = moving[src].nonzero()[0]
        src, dst = src[keep], dst[keep]
        es = e[src]
        q = np.where(stands[:, None], e, p)
        # round 1 compares every standing move with every candidate's Q; a later round only
        # those whose other cart was cancelled in the round before (its Q went back to P)
        k = stands[src].nonzero()[0]
        got_src, got_dst = [], []
        while len(k):
            dd = es[k] - q[dst[k]]
            hit = k[dd[:, 0] * dd[:, 0] + dd[:, 1] * dd[:, 1] < self._d2]
            if not len(hit):
                break
            got_src.append(src[hit])
            got_dst.append(dst[hit])
            cancelled = np.zeros(n, bool)
            cancelled[src[hit]] = True
            stands &= ~cancelled
            q[cancelled] = p[cancelled]
            k = (cancelled[dst] & stands[src]).nonzero()[0]
        if got_src:
            by_src, by_dst = np.concatenate(got_src), np.concatenate(got_dst)
            return Settlement(stands, moving, static, by_src, by_dst, len(got_src))
        return Settlement(stands, moving, static, none, none, 0)

    # ------------------------------------------------------------------ placement
    def overlaps(self, p) -> tuple[np.ndarray, np.ndarray]:
        """The pairs (i, j), i < j, of carts at ``p`` whose discs overlap, in order of i then j."""
        p = _points(p, "P")
        a, b = _cart_pairs(p, 2.0 * self.r)
        d = p[a] - p[b]
        hit = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < self._d2).nonzero()[0]
        i, j = np.minimum(a[hit], b[hit]), np.maximum(a[hit], b[hit])
        order = np.lexsort((j, i))
        return i[order], j[order]

    def static_overlaps(self, p) -> np.ndarray:
        """Whether each cart at ``p`` overlaps an obstacle, a wall or the border's band."""
        return ~self.clear(p, self.r)

    def clear(self, xy, radius: float, p=None, static: bool = True) -> np.ndarray:
        """Whether a disc of ``radius`` at each point of ``xy`` (m, 2) overlaps nothing: no cart
        at ``p`` (if given) and, with ``static``, no obstacle, wall or border band."""
        xy = _points(xy, "xy")
        radius = float(radius)
        ok = np.ones(len(xy), bool)
        if not len(xy):
            return ok
        if p is not None and len(p):
            p = _points(p, "P")
            reach = radius + self.r
            a, b = _near(xy, p, reach)
            d = xy[a] - p[b]
            ok[a[d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < reach * reach]] = False
        if static:
            if radius == self.r:
                ok[self._static_rows(xy, radius, self._bounds, self._shapes)] = False
            else:
                # another radius than a cart's: a grid of its own, made for the question
                shapes = _Shapes(self._a, self._b, self._rs, radius)
                ok[self._static_rows(xy, radius, self._bounds_of(radius), shapes)] = False
        return ok

    def first_overlap(self, x: float, y: float, radius: float, p=None) -> tuple[str, int] | None:
        """What a disc of ``radius`` at (x, y) would overlap first, for a refusal's message:
        ("cart", its index in ``p``), ("obstacle", k), ("wall", w) or ("border", -1); None if
        nothing."""
        if p is not None and len(p):
            hit = self.carts_overlapping((x, y), (x, y), radius, p)
            if len(hit):
                return ("cart", int(hit[0]))
        reach = radius + self._rs
        d2 = segment_d2(x, y, self._a[:, 0], self._a[:, 1], self._b[:, 0], self._b[:, 1])
        hit = (d2 < reach * reach).nonzero()[0]
        if len(hit):
            k = int(hit[0])
            return ("obstacle", k) if k < self.n_obstacles else ("wall", k - self.n_obstacles)
        if len(self._static_rows(np.array([[x, y]], float), radius, self._bounds_of(radius), None)):
            return ("border", -1)
        return None

    def carts_overlapping(self, a, b, radius: float, p) -> np.ndarray:
        """The indices of the carts at ``p`` whose discs overlap the capsule A-B of ``radius``
        (a disc when A = B): what an obstacle or a wall added at run time would overlap."""
        p = _points(p, "P")
        reach = radius + self.r
        d2 = segment_d2(p[:, 0], p[:, 1], float(a[0]), float(a[1]), float(b[0]), float(b[1]))
        return (d2 < reach * reach).nonzero()[0]

    # ------------------------------------------------------------------ the static world
    def _bounds_of(self, radius: float) -> tuple[float, np.ndarray] | None:
        """The border's bounds for a disc of ``radius``: its centre must satisfy lo <= x, y and
        x, y <= hi = (width - lo, height - lo); None without a border."""
        if self.border is None:
            return None
        lo = self.border + radius
        return lo, np.array([self.width - lo, self.height - lo])

    def _static_rows(self, pts: np.ndarray, radius: float, bounds, shapes) -> np.ndarray:
        """The rows of ``pts`` where a disc of ``radius`` overlaps the border's band (by its
        ``bounds``) or a shape of ``shapes`` (a _Shapes grown by ``radius``, or None)."""
        rows = np.zeros(0, np.int64)
        if bounds is not None:
            lo, hi = bounds
            x, y = pts[:, 0], pts[:, 1]
            rows = ((x < lo) | (x > hi[0]) | (y < lo) | (y > hi[1])).nonzero()[0]
        if shapes is None:
            return rows
        return np.concatenate([rows, shapes.hits(pts)])


def _points(v, name: str) -> np.ndarray:
    """``v`` as a float64 (n, 2) array of finite points (ValueError otherwise)."""
    a = np.asarray(v, dtype=np.float64)
    if a.size == 0:
        return np.zeros((0, 2))
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must be an (n, 2) array of points, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite")
    return a


def _radii(v, n: int, name: str) -> np.ndarray:
    """``v`` (one radius or n of them) as a float64 (n,) array of finite radii >= 0."""
    try:
        a = np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy() if n else np.zeros(0)
    except ValueError:
        raise ValueError(f"{name} must be one radius or one per shape ({n})") from None
    if not (np.isfinite(a).all() and (a >= 0).all()):
        raise ValueError(f"{name} must be finite radii >= 0")
    return a
