"""`fleet bench --quick`: every figure is measured and printed (a benchmark, so no speed is asserted)."""

import json
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.process]


def test_bench_quick_prints_every_figure(tmp_path):
    plot = tmp_path / "step.png"
    r = subprocess.run(
        [sys.executable, "-m", "fleet", "bench", "--quick", "--json", "--plot", str(plot)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout)
    assert res["inproc_lockstep"]["ticks_per_s"] > 0
    z = res["zenoh_lockstep"]
    assert z["ticks"] == 750 and z["ticks_per_s"] > 0 and 0 < z["ratio_to_inproc"]
    assert z["busiest_key_msgs_per_s"] > 0
    rt = res["realtime"][0]
    assert rt["agents"] == 25 and rt["latency_ms"]["p50"] is not None and 0 <= rt["miss_rate"] <= 1
    assert [w["agents"] for w in res["world_step_ms"]] == [25, 100, 250]
    assert all(w["step_ms"] > 0 for w in res["world_step_ms"])
    assert all(res["rss_mb"][k] > 0 for k in ("world", "monitor", "agent_max"))
    assert plot.stat().st_size > 0
    if res["echo_lockstep"] is not None:  # the echo tool lies beside the repository (../shared)
        assert res["echo_lockstep"]["ticks_per_s"] > 0 and z["ratio_to_echo"] > 0
    hl, hr = res["hosts_lockstep"], res["hosts_realtime"]
    assert [h["hosts"] for h in hl] == [5, 1]
    assert all(h["ticks_per_s"] > 0 and h["digest_equal"] is True for h in hl)
    assert hr["agents"] == 200 and hr["hosts"] == 2 and 0 <= hr["miss_rate"] <= 1
    hh = res["hall_hosts_realtime"]  # the baggage hall's carts on hosts, beside the paper's world
    assert hh["carts"] == 20 and hh["hosts"] == 2
    assert all(0 <= hh[k]["miss_rate"] <= 1 and hh[k]["agents"] == 20 for k in ("hall", "paper_world"))
    assert "bags_per_hour" in hh["hall"] and "bags_per_hour" not in hh["paper_world"]
    # the rl extra is part of `make test`, so the environment's figures are always there
    assert [e["agents"] for e in res["env_parallel"]] == [25, 1000]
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
    assert (
        all(m >= 0 for m in rec["realtime_25_misses"]["with"])
        and rec["size_300s_25_agents"]["bytes"] > 100_000
    )
    # issue 16's figures, each beside its baseline in the same run
    sc = res["scale"]
    assert sc["inproc_1000"]["digest_equal"] is True and sc["inproc_1000"]["ratio"] > 0
    assert sc["inproc_25"]["ratio"] > 0 and sc["build_1000_2500_s"] > 0
    assert sc["refused"]["cli_exit"] == 2 and "cannot each get a spot" in sc["refused"]["error"]
    assert sc["inproc_big"]["agents"] == 2500 and sc["inproc_big"]["ticks_per_s"] > 0
    assert hl[-1]["ratio_to_inproc"] > 0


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
