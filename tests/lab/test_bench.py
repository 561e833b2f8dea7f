"""`fleet bench`: every figure of the quick bench is measured and printed, on tiny sizes (a benchmark
is a command, `fleet bench --quick`, so no speed is asserted and no run is minutes long)."""

import json
import math
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.process]


def _numbers(x, where=""):
    """Every number in a JSON value, with where it is."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{where}.{k}")
    elif isinstance(x, list):
        for k, v in enumerate(x):
            yield from _numbers(v, f"{where}[{k}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield where, x


def test_bench_smoke_runs_every_figure_of_the_quick_bench(tmp_path):
    # the bench's machinery, every run of `fleet bench --quick` on tiny sizes (the hidden --smoke:
    # the quick bench itself is a command, minutes long, not a test); the sizes quick keeps are
    # test_the_quick_bench_keeps_its_sizes_and_the_smoke_has_its_shape's
    from fleet.lab.bench import SMOKE, table

    plot = tmp_path / "step.png"
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "bench", "--smoke", "--json", "--plot", str(plot)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout)
    quick_keys = {
        "machine",
        "inproc_lockstep",
        "echo_lockstep",
        "zenoh_lockstep",
        "realtime",
        "recording",
        "hosts_lockstep",
        "hosts_realtime",
        "hall_hosts_realtime",
        "contact",
        "world_step_ms",
        "env_parallel",
        "magent2",
        "env_vs_rware",
        "env_vs_vmas",
        "scale",
        "rss_mb",
    }
    peers = {
        "env_vs_magent2_fair",
        "env_vs_magent2",
        "env_vs_magent2_compiled",
        "env_arrays_vs_magent2_engine",
    }
    assert set(res) == quick_keys | (peers if res["magent2"] is not None else set())
    assert all(math.isfinite(v) for _, v in _numbers(res)), [
        w for w, v in _numbers(res) if not math.isfinite(v)
    ]
    assert res["inproc_lockstep"]["ticks_per_s"] > 0
    z = res["zenoh_lockstep"]
    assert z["ticks"] == SMOKE.lockstep_ticks and z["ticks_per_s"] > 0 and 0 < z["ratio_to_inproc"]
    assert z["agents"] == SMOKE.fleet and z["busiest_key_msgs_per_s"] > 0
    rt = res["realtime"][0]
    assert [r["agents"] for r in res["realtime"]] == list(SMOKE.realtime_fleets)
    assert rt["latency_ms"]["p50"] is not None and 0 <= rt["miss_rate"] <= 1
    assert [w["agents"] for w in res["world_step_ms"]] == [a for a, _, _ in SMOKE.world_steps]
    assert all(w["step_ms"] > 0 for w in res["world_step_ms"])
    assert all(res["rss_mb"][k] > 0 for k in ("world", "monitor", "agent_max"))
    assert plot.stat().st_size > 0
    if res["echo_lockstep"] is not None:  # the echo tool lies beside the repository (../shared)
        assert res["echo_lockstep"]["ticks_per_s"] > 0 and z["ratio_to_echo"] > 0
    hl, hr = res["hosts_lockstep"], res["hosts_realtime"]
    assert [h["hosts"] for h in hl] == list(SMOKE.host_counts)
    assert all(h["ticks_per_s"] > 0 and h["digest_equal"] is True for h in hl)
    assert (hr["agents"], hr["hosts"]) == (SMOKE.hosted[0], SMOKE.hosted[0] // SMOKE.hosted[1])
    assert 0 <= hr["miss_rate"] <= 1
    hh = res["hall_hosts_realtime"]  # the baggage hall's carts on hosts, beside the paper's world
    assert (hh["carts"], hh["hosts"]) == (SMOKE.hall[0], SMOKE.hall[0] // SMOKE.hall[1])
    assert all(
        0 <= hh[k]["miss_rate"] <= 1 and hh[k]["agents"] == SMOKE.hall[0] for k in ("hall", "paper_world")
    )
    assert "bags_per_hour" in hh["hall"] and "bags_per_hour" not in hh["paper_world"]
    # the rl extra is part of `make test`, so the environment's figures are always there
    assert [e["agents"] for e in res["env_parallel"]] == [a for a, _ in SMOKE.env_parallel]
    assert all(e["agent_steps_per_s"] > 0 for e in res["env_parallel"])
    if res["magent2"] is not None:  # the peers extra (make bench) adds MAgent2
        assert res["magent2"]["agents"] > 500 and res["magent2"]["agent_steps_per_s"] > 0
        assert res["env_vs_magent2"] > 0
        arrays = res["env_arrays_vs_magent2_engine"]  # step_arrays against MAgent2's engine
        assert [v["agents"] for v in arrays if not v["compiled"]] == [98, 968] and all(
            v["ratio"] > 0 for v in arrays
        )
    # what recording costs (the record extra is part of `make test`)
    rec = res["recording"]
    assert rec["zenoh_lockstep_ticks_per_s"]["ratio"] > 0 and rec["inproc_lockstep_ticks_per_s"]["ratio"] > 0
    assert len(rec["inproc_lockstep_ticks_per_s"]["with"]) == SMOKE.record_inproc[1]
    assert all(m >= 0 for m in rec["realtime_25_misses"]["with"]) and rec["size_300s_25_agents"]["bytes"] > 0
    # issue 16's figures, each beside its baseline in the same run
    sc = res["scale"]
    assert sc["inproc_1000"]["digest_equal"] is True and sc["inproc_1000"]["ratio"] > 0
    assert sc["inproc_25"]["ratio"] > 0 and sc["build_1000_2500_s"] > 0
    assert sc["refused"]["cli_exit"] == 2 and "cannot each get a spot" in sc["refused"]["error"]
    assert sc["inproc_big"]["agents"] == SMOKE.scale_big[0] and sc["inproc_big"]["ticks_per_s"] > 0
    assert hl[-1]["ratio_to_inproc"] > 0
    # issue 47's: block against pass in process, and realtime under block on learner hosts
    ct = res["contact"]
    assert [c["agents"] for c in ct["pairs"]] == [25, 1000] and all(c["block_cost"] > 0 for c in ct["pairs"])
    assert ct["hosts_realtime"]["hosts"] == 2 and ct["hosts_realtime"]["miss_rate"] >= 0
    # and the table that `fleet bench` prints without --json has a line for each of them
    assert len(table(res).splitlines()) >= 25


def test_the_quick_bench_keeps_its_sizes_and_the_smoke_has_its_shape():
    # what `fleet bench --quick` runs (the sizes the whole quick bench's test asserted on its
    # output before it became the smoke run above), and the smoke: the same runs, as many of each
    from dataclasses import fields

    from fleet.lab.bench import FULL, QUICK, SMOKE

    assert QUICK.quick and SMOKE.quick and not FULL.quick
    assert (QUICK.fleet, QUICK.lockstep_ticks, QUICK.realtime_fleets) == (25, 750, (25,))
    assert [a for a, _, _ in QUICK.world_steps] == [25, 100, 250]
    assert QUICK.host_counts == (5, 1) and QUICK.hosted == (200, 100) and QUICK.hall == (20, 10)
    assert [a for a, _ in QUICK.env_parallel] == [25, 1000] and QUICK.scale_big[0] == 2500
    assert QUICK.record_size_s == 300.0 and [a for a, _, _ in QUICK.scale_pairs] == [25, 1000]
    assert (FULL.fleet, FULL.lockstep_ticks, FULL.realtime_fleets) == (25, 3000, (25, 50))
    assert [a for a, _, _ in FULL.world_steps][-1] == 10_000 and FULL.scale_big[0] == 10_000
    for f in fields(QUICK):
        q, s = getattr(QUICK, f.name), getattr(SMOKE, f.name)
        assert type(q) is type(s) and (not isinstance(q, tuple) or len(q) == len(s)), f.name
    assert [a for a, _ in SMOKE.env_parallel] == [25, 1000]  # (the figures' names say these)
    assert [a for a, _, _ in SMOKE.scale_pairs] == [25, 1000]


def test_bench_beside_a_baseline_runs_the_same_simulation_in_interleaved_pairs():
    # the baseline is this very build here: the same digests, and ratios near 1 (not asserted)
    from fleet.lab.bench import BASELINE_RUNS, bench_baseline

    res = bench_baseline(sys.executable, quick=True, say=lambda m: None)
    assert res["baseline"]["python"] == sys.executable and res["baseline"]["version"]
    for name, *_, quick_pairs in BASELINE_RUNS:
        r = res[name]
        assert len(r["this"]) == len(r["baseline"]) == quick_pairs
        assert r["digest_equal"] is True and r["ratio"] > 0 and min(r["this"] + r["baseline"]) > 0


@pytest.mark.parametrize(
    "python, why",
    [("/nonexistent/python", "cannot run it"), ("/bin/true", "not a Python with fleet installed")],
)
def test_a_bad_baseline_is_refused_in_one_line_before_anything_runs(python, why):
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "bench", "--baseline", python],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and why in r.stderr and "Traceback" not in r.stderr and r.stdout == ""


def test_the_timing_helper_collects_the_garbage_before_its_clock_starts():
    # a full collection before the first step: the other side's objects are not collected (or
    # counted towards a full collection) inside this side's clock
    import gc

    from fleet.lab.peers import time_steps

    events = []

    def seen(phase, info):
        if phase == "stop":
            events.append(("collected", info["generation"]))

    class Env:
        agents = ["a"]

        def step(self, acts):
            events.append(("step",))

    gc.callbacks.append(seen)
    try:
        time_steps(Env(), lambda env, k: {"a": 0}, 2)
    finally:
        gc.callbacks.remove(seen)
    assert events.count(("step",)) == 2 and events.index(("collected", 2)) < events.index(("step",))


def test_every_environment_of_a_comparison_is_timed_on_its_step_alone(monkeypatch):
    # the one timing helper: a step that takes 5 ms behind actions that take 20 ms to draw
    # gives the step's rate, not the drawing's; and fleet.env's and MAgent2's figures both go
    # through it (MAgent2 where the peers extra is installed)
    import time as _time

    from fleet.lab import peers as bench

    class Slow:
        agents = ["a", "b"]

        def step(self, acts):
            _time.sleep(0.005)

    def draw(env, k):
        _time.sleep(0.02)
        return {a: 0 for a in env.agents}

    r = bench.time_steps(Slow(), draw, 10)
    assert (
        r["ticks"] == 10 and 0.05 <= r["step_seconds"] < 0.15
    )  # 10 steps of 5 ms, none of the 200 ms drawing
    assert 2 * 10 / 0.15 < r["agent_steps_per_s"] <= 2 * 10 / 0.05
    batched = bench.time_steps(
        Slow(), draw, 4, count=lambda acts: 50 * len(acts)
    )  # (VMAS: a batch per action)
    assert batched["agent_steps_per_s"] == pytest.approx(100 * 4 / batched["step_seconds"], rel=1e-3)
    seen = []
    real = bench.time_steps
    monkeypatch.setattr(
        bench,
        "time_steps",
        lambda env, f, n, **kw: seen.append(type(env).__module__) or real(env, f, n, **kw),
    )
    assert bench.bench_env(25, 5)["agent_steps_per_s"] > 0
    assert bench.bench_env(25, 5, arrays=True)["agent_steps_per_s"] > 0  # step_arrays, bound: "types"
    m = bench.bench_magent2(36, 3)
    me = bench.bench_magent2_arrays(36, 3)  # MAgent2's engine, bound: "types"
    w = bench.bench_rware(4, 3)
    v = bench.bench_vmas(8, 3)  # (the vmas extra: two environments of 4 agents, batched)
    assert len(seen) == 2 + (m is not None) + (me is not None) + (w is not None) + (v is not None)
    assert seen[1] == "types"
    if me is not None:
        assert me["agents"] == m["agents"] == 98 and me["ticks"] == 3 and me["agent_steps_per_s"] > 0
    if v is not None:  # VMAS's own step: each action a batch of one per environment, counted so
        assert (v["agents"], v["environments"], v["ticks"]) == (8, 2, 3) and seen[-1] == "types"
        assert v["agent_steps_per_s"] == pytest.approx(8 * 3 / v["step_seconds"], rel=1e-3)
    if w is not None:  # RWARE's own step, behind the same helper
        assert w["agents"] == 4 and w["ticks"] == 3 and w["agent_steps_per_s"] > 0
        assert seen[-1] == "types"  # (its bound step in a namespace: no adapter inside the clock)
