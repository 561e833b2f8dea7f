"""The large fleet's scan as compiled loops (an optional extra: ``pip install 'fleet[fast]'``,
numba), bit for bit the numpy scan of ``world/sensing.py`` (``Sensor._scan_pairs``): its two
grids (``grids``) and the pairs (``scan_pairs``), both in one call for a large fleet
(``grids_and_scan``); and fleet.env's states and rewards of scans (``episode``), bit for bit its
numpy encoders' (fleet.host.batch's).

The numpy scan pays for some forty array calls a tick, each over every candidate pair; this
loop visits each pair once. It does the same exactly rounded operations in the same order (the
differences, the square root, the surface subtraction, the comparison with the range, and the
portable arctangent of ``fleet.wire.arith.bearing_deg``, the scalar reference that the numpy
form equals), and lists a scan's entries in the same order (its obstacles, ascending index, then
its agents, in the agent grid's order). numba compiles without fast-math: no operation is fused
(FMA) or reordered, so every result is the IEEE-754 one (a test compares the two scans over
random worlds, bit for bit, and the pinned large fleet's digest holds with it on; another holds
``_bearings``, uncompiled, to ``bearing_deg`` where numba is not installed too).

Off by default, since numba costs a process about 120 MiB and 2 s at its first large scan:
``FLEET_KERNEL=on`` in the environment turns it on for every world of the process (and of the
processes it starts), ``kernel.use(True)`` for the worlds of this one (fleet.env's, say).
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np

from fleet.wire.arith import _A3, _A5, _ATAN, _STEP, ATAN_STEPS, R2D


def _available() -> bool:
    """Whether numba is installed (it is imported, and the loop compiled, on the first large
    scan with the loop on: a world that never turns it on never loads it)."""
    return importlib.util.find_spec("numba") is not None


#: The arctangent's table (``fleet.wire.arith``), as an array the compiled loop reads.
_ATAN_TABLE = np.array(_ATAN)


def _bearings(b, ey, eh, m, atan, kf, p) -> None:
    """``fleet.wire.arith.bearing_deg`` of the first ``m`` entries, operation for operation
    (``atan`` its table): each entry's offset x in ``b`` (its bearing written there), its y in
    ``ey``, its heading in ``eh``; ``kf`` and ``p`` scratch. Three plain loops rather than one
    call per entry, so that the compiler can run the first and the last four entries at a time
    (SIMD; the table's lookup, alone in the middle loop, would stop it): for 9,000 entries 24 us
    against 105 (one call per entry). The same operations on the same operands (the smaller
    magnitude over the larger, which is zero only when both are: then a divisor of 1 is taken
    and the bearing is 0, as the reference returns 0 there); no FMA, no reordering
    (``_loop``: no fast-math)."""
    for j in range(m):
        ax, ay = abs(b[j]), abs(ey[j])
        swap = ay > ax
        num = ax if swap else ay
        den = ay if swap else ax
        den = 1.0 if den == 0.0 else den
        t = num / den
        k = np.floor(t * ATAN_STEPS + 0.5)
        c = k * _STEP  # (k a small integer: the product is the reference's int k times _STEP)
        u = (t - c) / (1.0 + t * c)
        z = u * u
        kf[j] = k
        p[j] = u + u * (z * (_A3 + z * _A5))
    for j in range(m):
        kf[j] = atan[int(kf[j])]
    for j in range(m):
        dx, dy = b[j], ey[j]
        ax, ay = abs(dx), abs(dy)
        r = (kf[j] + p[j]) * R2D
        r = 90.0 - r if ay > ax else r
        r = 180.0 - r if dx < 0.0 else r
        r = -r if dy < 0.0 else r
        r = r - eh[j]
        r = r + 360.0 if r < 0.0 else r
        r = r + 360.0 if r < 0.0 else r
        b[j] = 0.0 if (r >= 360.0 or (ax == 0.0 and ay == 0.0)) else r


def _scan(
    px,
    py,
    theta,
    o_start,
    o_count,
    fx,
    fy,
    fr,
    ft,
    slots,
    cells,
    order,
    c_start,
    c_count,
    q,
    rng,
    surface,
    half,
    reach_a,
    atan,
    out_b,
    out_d,
    counts,
    n_obst,
    nearest,
    near_o,
):
    """Scan ``len(px)`` agents (slots ``slots``): row i's obstacle candidates are entries
    ``o_start[i]`` to ``o_start[i] + o_count[i]`` of the grid's lists (their x, y, radius in
    ``fx``, ``fy``, ``fr``), its agent candidates those of the agent grid's cells ``cells[i]``,
    in order (``order[c_start[c]:c_start[c] + c_count[c]]``, positions ``q``), itself left out.
    Writes each row's entries in range into ``out_b`` and ``out_d`` (its obstacles, then its
    agents), ``counts``, ``n_obst``, ``nearest`` and ``near_o`` (the nearest obstacle: the
    collisions' split by cause, ``Sensing.obstacle_within``); returns the entries written.

    A candidate is in range when its squared offset is below its threshold (``ft[j]`` for an
    obstacle, ``reach_a`` for an agent: ``reach_thresholds``, the least squared offset whose
    distance, rounded as the scan rounds it, is the range or more), which is the scan's own test
    ``distance < range`` to the bit, decided before any square root. So the first pass is
    straight-line work per candidate (each is written at the next entry, which moves on only
    when it is in range: no branch to mispredict), and the entries' distances
    (``_distances``), nearest and bearings (``_bearings``) are computed after, each in a loop of
    its own that runs four entries at a time (inside fleet.env's step at 968 agents the grids
    and scan take about 0.30 ms a call, against 0.38-0.41 for one loop with a branch and a
    bearing per candidate: docs/performance.md, round five). Consecutive cells of a row (a
    column of the 3 x 3, whose agents are consecutive in ``order``) are read as one run."""
    size = len(out_d)
    ey, eh = np.empty(size), np.empty(size)  # (each entry's y offset and heading)
    er = np.empty(size) if surface else ey  # (and radius, for surface distances)
    m = 0
    nc = cells.shape[1]
    for i in range(len(px)):
        x0, y0, h, me = px[i], py[i], theta[i], slots[i]
        first = m
        s = o_start[i]
        for j in range(s, s + o_count[i]):
            dx = fx[j] - x0
            dy = fy[j] - y0
            ss = dx * dx + dy * dy
            out_d[m] = ss
            out_b[m] = dx
            ey[m] = dy
            eh[m] = h
            if surface:
                er[m] = fr[j]
            m += 1 if ss < ft[j] else 0
        n_obst[i] = m - first
        jj = 0
        while jj < nc:
            c0 = c1 = cells[i, jj]
            jj += 1
            while jj < nc and cells[i, jj] == c1 + 1:  # (the next cell's agents follow in order)
                c1 += 1
                jj += 1
            for j in range(c_start[c0], c_start[c1] + c_count[c1]):
                k = order[j]
                dx = q[k, 0] - x0
                dy = q[k, 1] - y0
                ss = dx * dx + dy * dy
                out_d[m] = ss
                out_b[m] = dx
                ey[m] = dy
                eh[m] = h
                if surface:
                    er[m] = half
                m += 1 if (ss < reach_a and k != me) else 0
        counts[i] = m - first
    _distances_c(out_d, er, m, surface)
    at = 0
    for i in range(len(px)):
        best = np.inf
        for j in range(at, at + n_obst[i]):
            best = out_d[j] if out_d[j] < best else best
        near_o[i] = best
        for j in range(at + n_obst[i], at + counts[i]):
            best = out_d[j] if out_d[j] < best else best
        nearest[i] = best
        at += counts[i]
    _bearings_c(out_b, ey, eh, m, atan, np.empty(m), np.empty(m))
    return m


def _distances(d, er, m, surface) -> None:
    """The first ``m`` entries' distances from their squared offsets ``d`` (in place): the
    square root, less the radius ``er`` with ``surface`` (then never below 0), as the scan's
    test rounded them."""
    for j in range(m):
        x = np.sqrt(d[j])
        if surface:
            x = x - er[j]
            x = 0.0 if x < 0.0 else x
        d[j] = x


def _floor_div(a: float, b: float) -> float:
    """``a // b`` (Python's, numpy's: the floor of the exact quotient) for b > 0, mostly without
    its fmod: the rounded quotient, when it is not a whole number, has the exact quotient's floor
    (rounding to nearest cannot pass a whole number, which is a double here, without landing on
    it); when it is one, the exact quotient may lie just below it, and ``//`` decides (968
    divisions 0.9 us instead of 8)."""
    t = a / b
    f = np.floor(t)
    return f if f != t else a // b


def _grids(
    px,
    py,
    pos,
    deciding,
    ocell,
    ogx,
    ogy,
    ostart,
    ocount,
    acell,
    agx,
    agy,
    o_start,
    o_count,
    cells,
    order,
    c_start,
    c_count,
    cid,
):
    """The scan's two grids as ``Sensor._scan_pairs`` builds them with numpy, into the arrays
    given: each scanning agent's list in the obstacles' grid (``o_start``, ``o_count``: the list of
    its cell, ``ocell`` wide, clamped to the grid; ``_cells_of``), and the agents' grid of
    ``_agent_grid`` (cells ``acell`` wide, a ring of empty ones around the world: every agent's
    cell, ``cid``; the agents by cell, slot order within one: ``order``, a stable counting sort,
    which is what the stable argsort gives; each cell's ``c_start`` and ``c_count``; and each
    scanning agent's 3 x 3 cells, in ``_NEIGHBOURS``' order, ``cells``). Floor division and
    comparisons only (``_floor_div``: Python's float floor division, numba's, is numpy's)."""
    for i in range(len(px)):
        if ocount.shape[0] > 0:
            cx = int(_floor_div_c(px[i], ocell))
            cy = int(_floor_div_c(py[i], ocell))
            cx = min(max(cx, 0), ogx - 1)
            cy = min(max(cy, 0), ogy - 1)
            c = cx * ogy + cy
            o_start[i], o_count[i] = ostart[c], ocount[c]
        else:
            o_start[i], o_count[i] = 0, 0
    c_count[:] = 0
    for k in range(pos.shape[0]):
        qx = int(_floor_div_c(pos[k, 0], acell)) + 1
        qy = int(_floor_div_c(pos[k, 1], acell)) + 1
        qx = min(max(qx, 1), agx - 2)
        qy = min(max(qy, 1), agy - 2)
        cid[k] = qx * agy + qy
        c_count[cid[k]] += 1
    at = 0
    for c in range(len(c_count)):
        c_start[c] = at
        at += c_count[c]
    fill = c_start.copy()
    for k in range(pos.shape[0]):
        order[fill[cid[k]]] = k
        fill[cid[k]] += 1
    for i in range(len(deciding)):
        j = 0
        for di in range(-1, 2):
            for dj in range(-1, 2):
                cells[i, j] = cid[deciding[i]] + (di * agy + dj)
                j += 1


def _episode(fb, fd, bounds, rng, cardinal, h, w, states, rewards):
    """Each scan's state and reward as fleet.env's numpy encoders give them
    (``fleet.env.parallel.episode_rewards``): with ``cardinal``, Fig. 3's presence bits of the
    partitions (Front the most significant) and Algorithm 3's reward on the objects in Front
    (minus their count, else 5); else the nearest object's (the first of the smallest distance,
    seen within the range) angle and distance cells, formulas (1) and (2) clamped then truncated
    (``h`` angle cells, ``w`` distance cells), and Algorithm 2's reward on the distance. The
    same operations as numpy's, in its order."""
    for i in range(len(bounds) - 1):
        if cardinal:
            c0, c1, c2, c3 = 0, 0, 0, 0
            for j in range(bounds[i], bounds[i + 1]):
                q = int(((fb[j] + 45.0) % 360.0) // 90.0) % 4
                if q == 0:
                    c0 += 1
                elif q == 1:
                    c1 += 1
                elif q == 2:
                    c2 += 1
                else:
                    c3 += 1
            states[i] = (int(c0 > 0) << 3) | (int(c1 > 0) << 2) | (int(c2 > 0) << 1) | int(c3 > 0)
            rewards[i] = -float(c0) if c0 > 0 else 5.0
            continue
        best = np.inf
        k = -1
        for j in range(bounds[i], bounds[i + 1]):
            if fd[j] < best:
                best = fd[j]
                k = j
        angle, dist = (fb[k], best) if k >= 0 and best < rng else (0.0, rng)
        a = angle / 360.0 * float(h - 1)
        a = min(max(a, 0.0), float(h - 1))
        d = min(dist, rng) / rng * float(w - 1)
        d = min(max(d, 0.0), float(w - 1))
        states[i] = int(a) * w + int(d)
        rewards[i] = -10.0 if dist < 10 else (10.0 if dist < 20 else dist)


def _grids_and_scan(
    px,
    py,
    theta,
    pos,
    deciding,
    ocell,
    ogx,
    ogy,
    ostart,
    ocount,
    fx,
    fy,
    fr,
    ft,
    acell,
    agx,
    agy,
    rng,
    surface,
    half,
    reach_a,
    atan,
):
    """``_grids`` then ``_scan`` in one compiled call, the arrays made here: (flat bearings,
    flat distances, bounds, nearest, obstacles seen per row, nearest obstacle), as
    ``scan_pairs`` of ``grids`` gives them (one call from Python instead of two, and the most
    entries counted in the loop)."""
    n, n_all = len(px), pos.shape[0]
    o_start, o_count = np.empty(n, np.int64), np.empty(n, np.int64)
    cells, order = np.empty((n, 9), np.int64), np.empty(n_all, np.int64)
    c_start, c_count = np.empty(agx * agy, np.int64), np.empty(agx * agy, np.int64)
    cid = np.empty(n_all, np.int64)
    _grids_c(
        px,
        py,
        pos,
        deciding,
        ocell,
        ogx,
        ogy,
        ostart,
        ocount,
        acell,
        agx,
        agy,
        o_start,
        o_count,
        cells,
        order,
        c_start,
        c_count,
        cid,
    )
    total = 0  # (the most entries there can be: every candidate)
    for i in range(n):
        total += o_count[i]
        for j in range(9):
            total += c_count[cells[i, j]]
    out_b, out_d = np.empty(total), np.empty(total)
    counts, n_obst, nearest, near_o = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n)
    m = _scan_c(
        px,
        py,
        theta,
        o_start,
        o_count,
        fx,
        fy,
        fr,
        ft,
        deciding,
        cells,
        order,
        c_start,
        c_count,
        pos,
        rng,
        surface,
        half,
        reach_a,
        atan,
        out_b,
        out_d,
        counts,
        n_obst,
        nearest,
        near_o,
    )
    bounds = np.zeros(n + 1, np.int64)
    for i in range(n):
        bounds[i + 1] = bounds[i] + counts[i]
    return out_b[:m], out_d[:m], bounds, nearest, n_obst, near_o


_bearings_c = _distances_c = None  # (the compiled _bearings and _distances, which the compiled _scan calls)
_floor_div_c = None  # (the compiled _floor_div, inlined into the compiled _grids: set by _loop)
_grids_c = _scan_c = None  # (the compiled _grids and _scan, which _grids_and_scan calls: set by _loop)

#: Whether numba is installed; whether the compiled scan is on (FLEET_KERNEL=on, or ``use``).
AVAILABLE = _available()
ENABLED = AVAILABLE and os.environ.get("FLEET_KERNEL", "").lower() in ("on", "1", "yes", "numba")


def use(on: bool = True) -> bool:
    """Turn the compiled scan on or off for this process's worlds; whether it is on (it stays
    off without numba)."""
    global ENABLED
    ENABLED = bool(on) and AVAILABLE
    return ENABLED


_compiled: dict = {}


def _loop():
    """The compiled loop (compiled on first use; numba caches it beside this file)."""
    if not _compiled:
        from numba import njit  # lazy: an optional extra, loaded by the first large scan

        # (no division's check, so that its loops run four entries at a time: a divisor is never 0)
        _compiled["bearings"] = njit(cache=True, fastmath=False, error_model="numpy")(_bearings)
        globals()["_bearings_c"] = _compiled["bearings"]
        globals()["_distances_c"] = njit(cache=True, fastmath=False, error_model="numpy")(_distances)
        globals()["_floor_div_c"] = njit(inline="always", fastmath=False)(_floor_div)
        _compiled["scan"] = njit(cache=True, fastmath=False)(_scan)
        _compiled["grids"] = njit(cache=True, fastmath=False)(_grids)
        _compiled["episode"] = njit(cache=True, fastmath=False)(_episode)
        globals()["_grids_c"], globals()["_scan_c"] = _compiled["grids"], _compiled["scan"]
        _compiled["grids_and_scan"] = njit(cache=True, fastmath=False)(_grids_and_scan)
    return _compiled["scan"]


def episode(
    fb: np.ndarray, fd: np.ndarray, bounds: np.ndarray, sensor_range: float, cardinal: bool, h: int, w: int
) -> tuple[np.ndarray, np.ndarray]:
    """(states int64, rewards float64) of each scan, as fleet.env's numpy encoders give them, in
    one compiled pass (``_episode``; ENABLED must be true)."""
    _loop()
    n = len(bounds) - 1
    states, rewards = np.empty(n, np.int64), np.empty(n)
    _compiled["episode"](fb, fd, bounds, float(sensor_range), bool(cardinal), int(h), int(w), states, rewards)
    return states, rewards


def grids(px, py, pos, deciding, obstacle_grid: tuple, agent_grid: tuple) -> tuple:
    """(o_start, o_count, cells, order, c_start, c_count): the scanning agents' lists in the
    obstacles' grid (``obstacle_grid``: its cell width, columns, rows, each cell's list's start
    and count; no obstacles: empty counts) and the agents' grid (``agent_grid``: cell width,
    columns and rows, the ring included), as ``Sensor._cells_of`` and ``_agent_grid`` give them,
    compiled (ENABLED must be true): what ``grids_and_scan`` builds first, on its own."""
    _loop()
    n, n_all = len(px), len(pos)
    ocell, ogx, ogy, ostart, ocount = obstacle_grid
    acell, agx, agy = agent_grid
    o_start, o_count = np.empty(n, np.int64), np.empty(n, np.int64)
    cells, order = np.empty((n, 9), np.int64), np.empty(n_all, np.int64)
    c_start, c_count, cid = (
        np.empty(agx * agy, np.int64),
        np.empty(agx * agy, np.int64),
        np.empty(n_all, np.int64),
    )
    _compiled["grids"](
        px,
        py,
        pos,
        deciding,
        float(ocell),
        int(ogx),
        int(ogy),
        ostart,
        ocount,
        float(acell),
        int(agx),
        int(agy),
        o_start,
        o_count,
        cells,
        order,
        c_start,
        c_count,
        cid,
    )
    return o_start, o_count, cells, order, c_start, c_count


def grids_and_scan(
    px,
    py,
    theta,
    pos,
    deciding,
    obstacle_grid: tuple,
    fx,
    fy,
    fr,
    reach: tuple,
    agent_grid: tuple,
    rng: float,
    surface: bool,
    half: float,
) -> tuple:
    """``scan_pairs`` over ``grids``' lists in one compiled call (ENABLED must be true): (flat
    bearings, flat distances, bounds, nearest, obstacles seen per row, nearest obstacle)."""
    _loop()
    ocell, ogx, ogy, ostart, ocount = obstacle_grid
    acell, agx, agy = agent_grid
    ft, reach_a = reach
    return _compiled["grids_and_scan"](
        px,
        py,
        theta,
        pos,
        deciding,
        float(ocell),
        int(ogx),
        int(ogy),
        ostart,
        ocount,
        fx,
        fy,
        fr,
        ft,
        float(acell),
        int(agx),
        int(agy),
        float(rng),
        bool(surface),
        float(half),
        reach_a,
        _ATAN_TABLE,
    )


#: The bits of a double's neighbours a threshold's first bracket spans either side of its estimate.
_BRACKET = 64


def reach_thresholds(radii: np.ndarray, rng: float, surface: bool) -> np.ndarray:
    """For each radius, the least squared centre offset ``ss`` (a double) at which an object of
    that radius is out of the sensor's range ``rng`` as the scan rounds its distance:
    ``sqrt(ss) >= rng`` (centre distances), ``sqrt(ss) - r >= rng`` (surface), each operation
    rounded. Both are monotone in ``ss``, so ``ss < threshold`` is the scan's ``distance < rng``
    to the bit, for every ``ss``. Found once per distinct radius (centre distances: one for all)
    by bisection on the bits of non-negative doubles (which order as their integers), first
    within ``_BRACKET`` doubles of ``(rng + r)^2`` (where it lay in every case tried), else over all:
    square roots, subtractions and comparisons (portable). A 10,000-agent world's 2.5 million
    list entries: 0.35 s with surface distances, 4 ms centre to centre, against 0.5 s for one search
    per entry."""
    radii = np.asarray(radii, np.float64)
    if not surface:
        return np.full(len(radii), _least_out(np.zeros(1), rng, False)[0])
    distinct, each = np.unique(radii, return_inverse=True)
    return _least_out(distinct, rng, True)[each.ravel()]


def _least_out(r: np.ndarray, rng: float, surface: bool) -> np.ndarray:
    """``reach_thresholds`` of the radii ``r``, one search each."""
    with np.errstate(over="ignore"):  # (a square beyond the doubles: inf, whose bits bound the bracket)
        est = (rng + r) * (rng + r)

    def out(bits):  # (whether these squared offsets are out of range)
        d = np.sqrt(bits.view(np.float64))
        return (d - r if surface else d) >= rng

    top = np.float64(np.inf).view(np.int64)
    lo = np.maximum(est.view(np.int64) - _BRACKET, 0)
    hi = np.minimum(est.view(np.int64) + _BRACKET, top)
    wide = out(lo) | ~out(hi)  # (outside the bracket: all of them; inf is out of range, 0 is not)
    lo[wide], hi[wide] = 0, top
    while True:  # out(hi), not out(lo)
        go = hi - lo > 1
        if not go.any():
            return hi.view(np.float64)
        mid = lo + (hi - lo) // 2
        o = out(mid)
        hi = np.where(go & o, mid, hi)
        lo = np.where(go & ~o, mid, lo)


def thresholds(fr: np.ndarray, rng: float, surface: bool, half: float) -> tuple[np.ndarray, float]:
    """(the thresholds of an obstacle grid's entries, radii ``fr``; an agent's, radius ``half``):
    ``reach_thresholds``, for the scans' ``reach`` (a world keeps them with its grid's lists)."""
    return (
        reach_thresholds(fr, float(rng), bool(surface)),
        float(reach_thresholds(np.array([float(half)]), float(rng), bool(surface))[0]),
    )


def scan_pairs(
    px,
    py,
    theta,
    o_start,
    o_count,
    fx,
    fy,
    fr,
    reach: tuple,
    slots,
    cells,
    order,
    c_start,
    c_count,
    q,
    rng: float,
    surface: bool,
    half: float,
) -> tuple:
    """(flat bearings, flat distances, bounds, nearest, obstacles seen per row, nearest obstacle
    per row: inf where none is seen), as ``Sensor._scan_pairs`` gives the first five (the
    compiled loop; ENABLED must be true); ``reach``: ``thresholds`` of ``fr``."""
    n = len(px)
    most = int(c_count[cells].sum())  # portable: integers (agents in the cells looked in)
    total = int(o_count.sum()) + most  # portable: integers (the most entries there can be)
    out_b, out_d = np.empty(total), np.empty(total)
    counts, n_obst, nearest, near_o = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n)
    ft, reach_a = reach
    m = _loop()(
        px,
        py,
        theta,
        o_start,
        o_count,
        fx,
        fy,
        fr,
        ft,
        slots,
        cells,
        order,
        c_start,
        c_count,
        q,
        float(rng),
        bool(surface),
        float(half),
        reach_a,
        _ATAN_TABLE,
        out_b,
        out_d,
        counts,
        n_obst,
        nearest,
        near_o,
    )
    bounds = np.zeros(n + 1, dtype=np.int64)
    counts.cumsum(out=bounds[1:])
    return out_b[:m], out_d[:m], bounds, nearest, n_obst, near_o
