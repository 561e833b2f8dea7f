"""The large fleet's scan as compiled loops (an optional extra: ``pip install 'fleet[fast]'``,
numba), bit for bit the numpy scan of ``world/sensing.py`` (``Sensor``'s pairs): its two grids
(``grids``) and the pairs (``scan_pairs``), both in one call for a large fleet
(``grids_and_scan``).

The numpy scan pays for some forty array calls a tick, each over every candidate pair; this
loop visits each pair once. It does the same exactly rounded operations in the same order (the
differences, the square root, the surface subtraction, the comparison with the range, and the
bearings of ``fleet.rules.geometry``, whose compiled form it calls), and lists a scan's entries
in the same order (its obstacles, ascending index, then its agents, in the agent grid's order).
numba compiles without fast-math (``fleet.rules.compiled``): no operation is fused (FMA) or
reordered, so every result is the IEEE-754 one (a test compares the two scans over random worlds,
bit for bit, and the pinned large fleet's digest holds with it on).

Off by default, like every compiled form: ``FLEET_KERNEL=on`` or ``fleet.rules.compiled.use``.
"""

from __future__ import annotations

import numpy as np

from fleet.rules import compiled, geometry

__all__ = ["grids", "grids_and_scan", "reach_thresholds", "scan_pairs", "thresholds"]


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
    when it is in range: no branch to mispredict), and the entries' distances (``_distances``),
    nearest and bearings (``fleet.rules.geometry.bearings_loop``) are computed after, each in a
    loop of its own that runs four entries at a time (why this order pays: docs/performance.md,
    "The compiled scan"). Consecutive cells of a row (a column of the 3 x 3, whose agents are
    consecutive in ``order``) are read as one run."""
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
    it); when it is one, the exact quotient may lie just below it, and ``//`` decides (what it
    saves: docs/performance.md)."""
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
    """The scan's two grids as ``Sensor.scan_pairs`` builds them with numpy, into the arrays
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


# the compiled loops the compiled ones call, set by _loop: the bearings and distances the compiled
# _scan calls, _floor_div inlined into the compiled _grids, the _grids and _scan _grids_and_scan calls
_bearings_c = _distances_c = None
_floor_div_c = None
_grids_c = _scan_c = None

_compiled: dict = {}


def _loop():
    """The compiled loops (compiled on first use; numba caches them beside their files)."""
    if not _compiled:
        g = globals()
        g["_bearings_c"] = geometry.compiled_bearings()
        g["_distances_c"] = compiled.jit(_distances, error_model="numpy")
        g["_floor_div_c"] = compiled.jit(_floor_div, inline="always")
        _compiled["scan"] = compiled.jit(_scan)
        _compiled["grids"] = compiled.jit(_grids)
        g["_grids_c"], g["_scan_c"] = _compiled["grids"], _compiled["scan"]
        _compiled["grids_and_scan"] = compiled.jit(_grids_and_scan)
    return _compiled["scan"]


def grids(px, py, pos, deciding, obstacle_grid: tuple, agent_grid: tuple) -> tuple:
    """(o_start, o_count, cells, order, c_start, c_count): the scanning agents' lists in the
    obstacles' grid (``obstacle_grid``: its cell width, columns, rows, each cell's list's start
    and count; no obstacles: empty counts) and the agents' grid (``agent_grid``: cell width,
    columns and rows, the ring included), as ``Sensor._cells_of`` and ``_agent_grid`` give them,
    compiled (the compiled forms on: ``fleet.rules.compiled``): what ``grids_and_scan`` builds
    first, on its own."""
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
    """``scan_pairs`` over ``grids``' lists in one compiled call (the compiled forms on:
    ``fleet.rules.compiled``): (flat bearings, flat distances, bounds, nearest, obstacles seen
    per row, nearest obstacle)."""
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
        geometry.atan_array(),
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
    square roots, subtractions and comparisons (portable); far quicker than one search per list
    entry (docs/performance.md)."""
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
    per row: inf where none is seen), as ``Sensor.scan_pairs`` gives the first five (the
    compiled loop; the compiled forms on: fleet.rules.compiled); ``reach``: ``thresholds`` of ``fr``."""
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
        geometry.atan_array(),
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
