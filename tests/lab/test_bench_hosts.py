"""The bench's 2,000-agent realtime check on learner hosts: what it runs and when it is met
(the runs themselves take minutes: ``fleet bench`` makes them, not the suite)."""

from fleet.lab import bench


def test_the_2000_agent_check_runs_each_run_alike_and_is_met_only_if_every_run_is(monkeypatch):
    calls = []
    rates = iter([0.004, 0.012, 0.0])

    def realtime(agents, seconds, *extra, env=None):
        calls.append((agents, seconds, extra, env))
        return {"agents": agents, "miss_rate": next(rates), "ticks_per_s": 120.0}

    monkeypatch.setattr(bench, "realtime", realtime)
    monkeypatch.setattr(bench.compiled_forms, "AVAILABLE", True)
    out = bench.bench_hosts_2000(3, 60.0, say=lambda *_: None)
    assert len(calls) == 3 and len(set(map(repr, calls))) == 1  # three runs of the same fleet
    agents, seconds, extra, env = calls[0]
    assert (agents, seconds, env) == (2000, 60.0, {"FLEET_KERNEL": "on"})
    assert extra[extra.index("--agents-per-process") + 1] == "1000"  # 2 hosts
    assert extra[extra.index("--obstacles") + 1] == "20000"  # the paper's density
    assert out["scan"] == "compiled" and out["met"] is False  # one run of three over 1%
    monkeypatch.setattr(bench.compiled_forms, "AVAILABLE", False)
    rates = iter([0.0, 0.0, 0.01])
    calls.clear()
    out = bench.bench_hosts_2000(3, 60.0, say=lambda *_: None)
    assert calls[0][3] is None and out["scan"] == "numpy" and out["met"] is True
