"""`fleet sweep`'s pure parts: the grid, its points and jobs, the figures (no run)."""

from pathlib import Path

import pytest

from fleet.lab.executors import make_executor
from fleet.lab.runs import ResultStore, run_hash
from fleet.lab.sweep import (
    load_grid,
    parse_grid,
    point_name,
    points,
    sweep_figures,
    sweep_work,
)
from fleet.monitor.stats import BOOTSTRAP
from fleet.wire.errors import ConfigError


def base(**over) -> dict:
    from fleet.run.options import SPEC

    return {**{o.dest: o.default for o in SPEC}, **over}


def test_a_grid_names_fleet_run_options_and_parses_their_values():
    g = parse_grid(
        "alpha=0.5,1.0 gamma=0.8 --approach=cardinal,angle-distance wait=off,on tick-rate=62.5 agents=10"
    )
    assert g == {
        "alpha": [0.5, 1.0],
        "gamma": [0.8],
        "approach": ["cardinal", "angle-distance"],
        "wait": [False, True],
        "tick_rate": [62.5],
        "agents": [10],
    }
    assert [point_name(p) for p in points({"alpha": [0.5, 1.0], "gamma": [0.8, 0.95]})] == [
        "alpha=0.5 gamma=0.8",
        "alpha=0.5 gamma=0.95",
        "alpha=1 gamma=0.8",
        "alpha=1 gamma=0.95",
    ]


@pytest.mark.parametrize(
    "text, says",
    [
        ("", "empty"),
        ("alpha", "name=v1"),
        ("alpha=", "name=v1"),
        ("colour=red", "not a `fleet run` option"),
        ("seed=1,2", "use --repeats"),
        ("out=x", "cannot be swept"),
        ("clock=realtime", "cannot be swept"),
        ("alpha=fast", "a finite number"),
        ("alpha=nan", "a finite number"),
        ("agents=2.5", "a whole number"),
        ("wait=maybe", "true or false"),
        ("approach=polar", "one of"),
        ("alpha=1 alpha=2", "twice"),
        ("alpha=1,1.0", "twice"),
        ("alpha=0.5,,1", "not a finite number"),
        ("agents=\u0663", "a whole number"),
        ("alpha=\uff11", "a finite number"),
    ],
)
def test_a_bad_grid_is_refused_in_one_line(text, says):
    with pytest.raises(ConfigError) as e:
        parse_grid(text)
    assert says in str(e.value) and "\n" not in str(e.value)


def test_grid_files_in_toml_and_json(tmp_path):
    t = tmp_path / "g.toml"
    t.write_text('alpha = [0.5, 1.0]\nexploration = 0.01\napproach = ["cardinal"]\nborder = [true, false]\n')
    assert load_grid(t) == {
        "alpha": [0.5, 1.0],
        "exploration": [0.01],
        "approach": ["cardinal"],
        "border": [True, False],
    }
    j = tmp_path / "g.json"
    j.write_text('{"gamma": [0.8, 0.95], "agents": [10, 20]}')
    assert load_grid(j) == {"gamma": [0.8, 0.95], "agents": [10, 20]}
    for name, text, says in (
        ("bad.toml", "alpha = [", "not valid TOML"),
        ("bad.json", "[1, 2]", "a table"),
        ("nest.json", '{"alpha": [[1]]}', "a value or a list"),
        ("int.json", '{"agents": [2.5]}', "a whole number"),
    ):
        (tmp_path / name).write_text(text)
        with pytest.raises(ConfigError, match=says):
            load_grid(tmp_path / name)
    with pytest.raises(ConfigError, match="no such file|No such file"):
        load_grid(tmp_path / "missing.toml")


def test_the_jobs_are_checked_like_fleet_run_and_paired_by_seed(tmp_path):
    grid = {"alpha": [0.5, 1.0], "agents": [5]}
    work = sweep_work(grid, base(seed=10, obstacles=20), 3, 5.0, tmp_path)
    assert len(work) == 6 and sorted({w["seed"] for w in work}) == [11, 12, 13]
    assert {w["condition"].learner["alpha"] for w in work} == {0.5, 1.0}
    assert all(w["condition"].world["n_agents"] == 5 and "seed" not in w["condition"].world for w in work)
    assert len({run_hash(w) for w in work}) == 6  # every run its own result
    # the same configuration reached from another grid is the same run (a resumed sweep reuses it)
    again = sweep_work(
        {"agents": [5], "alpha": [1.0]}, base(seed=10, obstacles=20), 1, 5.0, tmp_path / "other"
    )
    assert run_hash(again[0]) in {run_hash(w) for w in work}
    with pytest.raises(ConfigError, match="gamma"):
        sweep_work({"gamma": [1.5]}, base(), 1, 5.0, tmp_path)  # LearnerConfig's own check
    with pytest.raises(ConfigError, match="repeats"):
        sweep_work(grid, base(), 0, 5.0, tmp_path)
    with pytest.raises(ConfigError, match="duration"):
        sweep_work(grid, base(), 1, float("inf"), tmp_path)
    with pytest.raises(ConfigError, match="agents"):
        sweep_work({"agents": [100000]}, base(size="100x100"), 1, 5.0, tmp_path)  # no room: refused at once


def _result(cond: str, seed: int, cpd: float) -> dict:
    return {
        "experiment": "sweep",
        "condition": cond,
        "seed": seed,
        "summary": {
            "collisions_per_distance": cpd,
            "collisions": cpd * 1000,
            "distance": 1000.0,
            "leaves": 1,
            "mean_reward": 1.0,
            "digest": f"{cond}-{seed}",
        },
    }


def test_the_figures_name_the_best_setting_and_how_sure_the_sweep_is():
    grid = {"alpha": [0.5, 1.0], "gamma": [0.8, 0.95]}
    level = {
        "alpha=0.5 gamma=0.8": 0.10,
        "alpha=0.5 gamma=0.95": 0.05,
        "alpha=1 gamma=0.8": 0.12,
        "alpha=1 gamma=0.95": 0.08,
    }
    results = [_result(c, s, v * (1 + 0.01 * s)) for c, v in level.items() for s in range(1, 6)]
    fig = sweep_figures(grid, results)
    b = fig["best"]
    assert b["name"] == "alpha=0.5 gamma=0.95" and b["runner_up"] == "alpha=1 gamma=0.95"
    assert b["ratio_to_runner_up"]["mean"] == pytest.approx(0.625) and b["clear"] is True
    assert b["beats_runner_up"] == {"seeds": 5, "of": 5} and b["p_best"] == 1.0
    hm = fig["heatmap"]
    assert (hm["x"], hm["y"], hm["xs"], hm["ys"]) == ("alpha", "gamma", [0.5, 1.0], [0.8, 0.95])
    assert hm["cells"][1][0] == pytest.approx(0.05 * 1.03) and hm["cells"][0][1] == pytest.approx(0.12 * 1.03)
    # two conditions a seed apart on either side: the sweep cannot tell them apart, and says so
    noisy = [_result("alpha=0.5 gamma=0.8", s, 0.1 + (0.01 if s % 2 else -0.01)) for s in range(1, 7)]
    noisy += [_result("alpha=1 gamma=0.8", s, 0.1 + (-0.011 if s % 2 else 0.0105)) for s in range(1, 7)]
    fig = sweep_figures({"alpha": [0.5, 1.0], "gamma": [0.8]}, noisy)
    assert fig["best"]["clear"] is False and 0.2 < fig["best"]["p_best"] < 0.8
    wins = fig["best"]["p_best"] * BOOTSTRAP  # a share of the statistics module's resamples
    assert abs(wins - round(wins)) < 1e-6
    assert fig["heatmap"]["y"] is None  # one parameter varies: a curve, not a heatmap
    with pytest.raises(ConfigError, match="heatmap"):
        sweep_figures(grid, results, heatmap=("alpha", "speed"))
    with pytest.raises(ConfigError, match="metric"):
        sweep_figures(grid, results, metric="distance")  # higher is better there: not a metric to minimise


def test_the_result_store_keeps_whole_results_only(tmp_path):
    store = ResultStore(tmp_path / "results")
    store.save("abc", {"summary": {"x": 1}, "series": [], "files": {"big": b"..."}})
    assert store.load("abc") == {"summary": {"x": 1}, "series": [], "key": "abc"}  # (files go to the run dir)
    store.path("torn").write_text('{"summary": ')
    store.path("other").write_text('{"key": "else", "summary": {}, "series": []}')
    assert store.load("torn") is None and store.load("other") is None and store.load("missing") is None
    store.drop("abc")
    assert store.load("abc") is None


def test_executors_refuse_what_cannot_work_in_one_line():
    for kind, jobs, sched, says in (
        ("ray", 2, None, "one of local, dask"),
        ("local", 0, None, "at least 1"),
        ("local", 2, "tcp://127.0.0.1:8786", "need --executor dask"),
        ("dask", 1, "127.0.0.1:8786", "tcp://HOST:PORT"),
        ("dask", 1, "http://h:1", "tcp://HOST:PORT"),
    ):
        with pytest.raises(ConfigError) as e:
            make_executor(kind, jobs, sched)
        assert says in str(e.value)
    with pytest.raises(ConfigError, match="need a tls://"):
        make_executor("dask", 1, "tcp://127.0.0.1:1", {"tls_ca_file": Path("ca.pem")})
    with pytest.raises(ConfigError, match="--tls-cert, --tls-key"):
        make_executor("dask", 1, "tls://127.0.0.1:1", {"tls_ca_file": Path("ca.pem")})


class _InThisProcess:
    """An executor that runs each job here, optionally as another fleet version would answer."""

    name = "here"

    def __init__(self, version: str | None = None) -> None:
        self.version, self.ran = version, []

    def run(self, fn, items, done):
        for k, p in items.items():
            r = fn(p)
            self.ran.append(k)
            done(k, r if self.version is None else {**r, "fleet": self.version})


def test_run_work_resumes_from_the_store_and_refuses_another_fleet_version(tmp_path):
    from fleet.lab.runs import run_work
    from fleet.wire.errors import RunError

    work = sweep_work({"alpha": [0.5, 1.0]}, base(agents=3, obstacles=10), 1, 1.0, tmp_path)
    store = ResultStore(tmp_path / "results")
    ex = _InThisProcess()
    results, counts = run_work(work, executor=ex, store=store, resume=True)
    assert (
        counts["ran"] == 2
        and len(ex.ran) == 2
        and all((tmp_path / w["out"] / "summary.json").exists() for w in work)
    )
    assert (
        str(tmp_path / "runs") in (tmp_path / work[0]["out"] / "summary.json").read_text()
    )  # its place, not a temp dir
    store.drop(run_hash(work[1]))
    again, counts = run_work(work, executor=(ex := _InThisProcess()), store=store, resume=True)
    assert (counts["ran"], counts["resumed"], ex.ran) == (1, 1, [run_hash(work[1])])
    assert [r["summary"]["digest"] for r in again] == [r["summary"]["digest"] for r in results]
    with pytest.raises(RunError, match="runs fleet 0.0.1"):
        run_work(work, executor=_InThisProcess("0.0.1"), store=store, resume=False)


def test_a_stored_result_of_another_run_or_a_malformed_one_runs_again(tmp_path):
    # a result file whose key is this run's but which holds another run's figures once made that
    # condition vanish from the report; a malformed one gave a traceback
    import json

    from fleet.lab.conditions import Condition
    from fleet.lab.runs import ResultStore

    store = ResultStore(tmp_path)
    cond = Condition("border", "with border", {}, {})
    job = {"condition": cond, "seed": 3}
    good = {
        "key": "k",
        "experiment": "border",
        "condition": "with border",
        "seed": 3,
        "summary": {},
        "series": [],
    }
    store.path("k").write_text(json.dumps(good))
    assert store.load("k", job) == good
    for bad in (
        {**good, "condition": "without border"},
        {**good, "seed": 4},
        {**good, "summary": [1]},
        {**good, "series": [1, 2]},
    ):
        store.path("k").write_text(json.dumps(bad))
        assert store.load("k", job) is None
    store.path("k").write_text("[" * 30_000 + "]" * 30_000)
    assert store.load("k", job) is None
