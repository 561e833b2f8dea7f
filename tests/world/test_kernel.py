"""The compiled scan (world/kernel.py, the fast extra) gives the numpy scan's every bit: the
same bearings, distances, bounds, nearest distances and obstacle counts, over random worlds
that move, with both distance kinds, waiting agents, no obstacles and a crowded small fleet;
and the pinned large digest holds with it off as with it on (the bearings' and the encoders'
compiled forms: tests/rules/test_forms.py)."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.rules import compiled
from fleet.wire.world_config import WorldConfig
from fleet.world import kernel
from fleet.world.sensing import Sensing
from fleet.world.sim import World

needs_numba = pytest.mark.skipif(
    not compiled.AVAILABLE, reason="numba is not installed (pip install 'fleet[fast]')"
)


def _floor_div_cases() -> list[tuple[float, float]]:
    # quotients that round onto a whole number while the exact one lies just below (the fmod
    # decides), on it, just above, and plain ones; cells as the grids' (not exact in binary)
    rng = np.random.default_rng(3)
    cases = []
    for c in (52.55, 110.1, 0.1, 3.0, 105.0, 1.0 / 3.0):
        for k in range(0, 200):
            x = k * c
            cases += [(np.nextafter(x, -np.inf), c), (x, c), (np.nextafter(x, np.inf), c), (round(x, 2), c)]
    cases += list(zip(rng.uniform(-10.0, 8000.0, 20_000).tolist(), rng.uniform(0.05, 200.0, 20_000).tolist()))
    return cases + [(0.0, 7.0), (-0.0, 7.0), (-1e-9, 52.55), (5e-324, 1.0)]


def test_the_grids_floor_division_is_python_s():
    cases = _floor_div_cases()
    assert (
        sum(a / b == int(a / b) and a // b != a / b for a, b in cases) >= 10
    )  # (the cases the fmod decides)
    for a, b in cases:
        got = kernel._floor_div(a, b)
        assert got == a // b and math.copysign(1.0, got) == math.copysign(1.0, a // b), (a, b)


@needs_numba
def test_the_compiled_floor_division_is_python_s():
    from numba import njit

    kernel._loop()
    f = kernel._floor_div_c

    @njit
    def each(a, b, out):
        for i in range(len(a)):
            out[i] = f(a[i], b[i])

    a, b = (np.array(v) for v in zip(*_floor_div_cases()))
    out = np.empty(len(a))
    each(a, b, out)
    assert out.tobytes() == (a // b).tobytes()


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.5, 1000.0),
    st.lists(
        st.one_of(st.just(0.0), st.floats(0.0, 200.0), st.floats(1e-300, 1e-3)), min_size=1, max_size=20
    ),
    st.booleans(),
)
def test_the_reach_thresholds_are_the_scan_s_range_test_to_the_bit(rng, radii, surface):
    # ss < threshold is the scan's own test (the rounded distance below the range), at the
    # threshold and one double below it (so every ss: the test is monotone), by plain floats
    t = kernel.reach_thresholds(np.array(radii), rng, surface)

    def seen(ss, r):
        d = math.sqrt(ss)
        return (d - r if surface else d) < rng

    for ss, r in zip(t.tolist(), radii):
        assert not seen(ss, r) and seen(math.nextafter(ss, 0.0), r), (rng, r, surface, ss)


def test_a_threshold_outside_its_first_bracket_is_found_all_the_same(monkeypatch):
    # with no bracket at all every threshold takes the bisection over all doubles: the same
    # thresholds as the bracketed search (radii from none to far beyond the range, and one whose
    # square overflows: then nothing finite is out of range)
    radii = np.array([0.0, 1e-300, 2.5, 5.0, 99.75, 1e17, 1e300])
    want = [kernel.reach_thresholds(radii, rng, s) for rng in (1.0, 100.0, 37.3) for s in (True, False)]
    monkeypatch.setattr(kernel, "_BRACKET", 0)
    got = [kernel.reach_thresholds(radii, rng, s) for rng in (1.0, 100.0, 37.3) for s in (True, False)]
    assert all(a.tobytes() == b.tobytes() for a, b in zip(got, want))
    assert want[0][-1] == math.inf and want[1][-1] == 1.0


def both(w: World, deciding) -> tuple:
    """The pairs scan of ``deciding`` with the compiled loop and with numpy, and each scan's
    obstacles closer than the collision distance, the range and a distance between
    (``Sensing.obstacle_within``: the compiled scan's nearest obstacles, the flat scans')."""
    out = []
    for on in (True, False):
        compiled.use(on)
        try:
            scan = w.sensor.scan_pairs(deciding, w.pos, w.turns, w.layout)
            b, d, bounds, nearest, n_obstacles, near = scan
            scans = Sensing(0, list(deciding), b, d, bounds, [], n_obstacles, near)
            rows = np.arange(len(deciding))
            within = [
                scans.obstacle_within(rows, near)
                for near in (w.config.collision_distance, 37.25, w.config.sensor_range)
            ]
            out.append((b, d, bounds, nearest, n_obstacles, *within))
            if not on:
                assert near is None  # (numpy's: from the flat scans)
        finally:
            compiled.use(False)
    return out


@needs_numba
@pytest.mark.parametrize(
    "agents, obstacles, size, distance",
    [
        (300, 3000, (3000.0, 1900.0), "centre"),
        (300, 3000, (3000.0, 1900.0), "surface"),
        (120, 0, (1500.0, 1000.0), "surface"),  # no obstacles: only the agents' grid
        (70, 200, (400.0, 300.0), "centre"),  # crowded: the agents close together
        (30, 100, (300.0, 200.0), "surface"),  # a small fleet: every agent a candidate
    ],
)
def test_the_compiled_scan_is_the_numpy_scan_to_the_bit(agents, obstacles, size, distance):
    w = World(
        WorldConfig(
            n_agents=agents, n_obstacles=obstacles, width=size[0], height=size[1], seed=5, distance=distance
        )
    )
    rng = np.random.default_rng(1)
    close = 0
    for t in range(25):
        deciding = np.arange(agents) if t % 3 else np.sort(rng.choice(agents, agents // 2, replace=False))
        fast, slow = both(w, deciding)
        for a, b in zip(fast, slow):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
        close += int(fast[-2].sum())
        w.step({aid: int(k) for aid, k in zip(w.ids, rng.integers(0, 4, agents))})
    assert close > 0 or not obstacles  # (obstacles within 37.25 seen: the split is not all False)


@needs_numba
def test_the_range_thresholds_follow_the_obstacles_when_they_change():
    # the world keeps the compiled scan's thresholds with its grid's lists: an obstacle of a new,
    # larger radius added on an agent, then removed again, each scan still the numpy one's
    w = World(
        WorldConfig(n_agents=120, n_obstacles=600, width=1500.0, height=1000.0, seed=4, distance="surface")
    )
    every = np.arange(120)
    kept, close = [], []
    added = []
    for change in (
        lambda: added.append(w.add_obstacle(*w.pos[0], radius=40.0)),
        lambda: w.remove_obstacle(obstacle_id=added[0]),
    ):
        change()
        fast, slow = both(w, every)
        kept.append(w.sensor._reach[1])
        close.append(bool(fast[-3][0]))  # (agent 0 within the collision distance of an obstacle)
        for a, b in zip(fast, slow):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    assert kept[0] is not kept[1] and close[0]  # (made again for each grid; agent 0 on the new one)


@needs_numba
def test_the_compiled_grids_are_numpy_s_on_the_cells_edges():
    # positions about the cells' edges, among them those where x / cell rounds up onto the edge
    # while x // cell (floor of the exact quotient, numpy's and Python's) stays below it (cells
    # of 52.55 and 110.1 px: not exact in binary), on the world's border and one outside it
    # (clamped): the same cells, lists and order as _cells_of and _agent_grid
    w = World(
        WorldConfig(n_agents=200, n_obstacles=800, width=2000.0, height=1300.0, seed=2, sensor_range=100.1)
    )
    cell, gx, gy, start, count = w.sensor.grid(w.layout)[:5]
    acell = w.sensor._agent_grid_shape(w.layout)[0]
    xs = [
        np.nextafter(x, x + d)
        for c in (cell, acell)
        for k in range(1, 19)
        for x in (round(k * c, 1), round(k * c, 2))
        for d in (-1.0, 0.0, 1.0)
    ]
    assert (
        sum(int(x / c) != int(x // c) for x in xs for c in (cell, acell)) >= 10
    )  # (the edges that tell them apart)
    rng = np.random.default_rng(2)
    w.pos[:] = np.column_stack(
        [rng.choice(np.clip(xs, 0.0, 1999.0), 200), rng.choice(np.clip(xs, 0.0, 1299.0), 200)]
    )
    w.pos[0] = (2000.0, -1e-9)
    deciding = np.sort(rng.choice(200, 150, replace=False))
    p = w.pos[deciding]
    compiled.use(True)
    try:
        got = kernel.grids(
            p[:, 0],
            p[:, 1],
            w.pos,
            deciding,
            (cell, gx, gy, start, count),
            w.sensor._agent_grid_shape(w.layout),
        )
    finally:
        compiled.use(False)
    c = w.sensor._cells_of(p, cell, gx, gy)
    want = (start[c], count[c], *w.sensor._agent_grid(w.pos, deciding, w.layout))
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    fast, plain = both(w, deciding)  # (and the scan that builds them in the same call: the same)
    for a, b in zip(fast, plain):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@needs_numba
def test_the_pinned_large_digest_holds_with_the_compiled_scan(tmp_path, monkeypatch):
    from fleet.run.inproc import run_inproc
    from tests.run.test_digest_pinned import PINNED_LARGE, large_spec

    monkeypatch.setattr(compiled, "ENABLED", True)
    s = run_inproc(large_spec(tmp_path / "large"), progress=False)
    assert (s["digest"], s["collisions"]) == PINNED_LARGE


@needs_numba
@pytest.mark.parametrize("value, on", [("on", True), ("off", False), ("", False)])
def test_fleet_kernel_turns_the_loop_on_and_the_default_is_off(value, on):
    env = {**os.environ, "FLEET_KERNEL": value}
    code = "from fleet.rules import compiled as c; print(c.ENABLED, c.use(False), c.use(True))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.stdout.split() == [str(on), "False", "True"], r.stderr


@needs_numba
def test_a_blocking_large_fleet_is_the_same_run_with_the_compiled_scan(tmp_path, monkeypatch):
    # contact block (issue 47): the moves are settled by fleet.world.contact's numpy alone, on
    # either scan; the compiled scan's run is numpy's to the bit
    import dataclasses

    from fleet.run.inproc import run_inproc
    from tests.run.test_digest_pinned import large_spec

    spec = large_spec(tmp_path / "n")
    spec = dataclasses.replace(spec, world=spec.world.replace(contact="block"), duration=2.0)
    monkeypatch.setattr(compiled, "ENABLED", False)
    plain = run_inproc(spec, progress=False)
    monkeypatch.setattr(compiled, "ENABLED", True)
    fast = run_inproc(dataclasses.replace(spec, out=tmp_path / "c"), progress=False)
    assert plain["digest"] == fast["digest"] and plain["contacts"] == fast["contacts"] > 0
