"""The throughput experiment (lab/throughput.py): its conditions, the knee and its bootstrap
interval, the figures (congestion loss against the ghosts, paired by seed) on made-up results,
and one small real run through the command."""

import json
import subprocess

import pytest

from fleet.lab.conditions import CARRIERS, condition_of, throughput_conditions
from fleet.lab.throughput import knee, knee_interval, throughput_figures, write_report
from fleet.monitor.stats import BOOTSTRAP
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.world_config import WorldConfig
from tests.integration.conftest import fleet_cmd


def test_every_condition_is_a_valid_run_of_the_scenario_and_named_so_it_can_be_rebuilt():
    conds = throughput_conditions("hall", (2, 8))
    assert len(conds) == 2 * len(CARRIERS)
    for c in conds:
        w, lc = WorldConfig(**{**c.world, "seed": 1}), LearnerConfig(**c.learner)
        assert w.scenario and w.wait_enabled and w.n_agents in (2, 8)
        assert condition_of("throughput", c.name) == c  # a committed run can be replayed from its name
        if "negotiation" in c.name:
            assert w.odometry and lc.negotiate
    assert (
        condition_of("throughput", "hall nobody 4") is None
        and condition_of("throughput", "moon reactive 4") is None
    )


def test_the_knee_is_the_first_size_past_which_the_next_adds_less_than_5_percent():
    counts = [2, 4, 8, 16]
    assert knee([100.0, 190.0, 199.0, 200.0], counts) == 4  # 8 adds 4.7%
    assert knee([100.0, 200.0, 400.0, 800.0], counts) is None  # every step still pays
    assert knee([0.0, 0.0, 0.0, 0.0], counts) is None  # nothing delivered: no knee
    assert knee([100.0, 90.0, 200.0, 210.0], counts) == 2  # a drop is less than 5% more


def test_the_knee_s_interval_resamples_the_seeds_paired_and_is_the_same_twice():
    counts = [2, 4, 8]
    steady = [[100.0, 101.0, 99.0], [200.0, 202.0, 198.0], [201.0, 203.0, 199.0]]
    k = knee_interval(steady, counts)
    assert k == {"knee": 4, "lo": 4, "hi": 4, "none_share": 0.0}
    noisy = [[100.0, 100.0, 100.0], [150.0, 100.0, 190.0], [150.0, 200.0, 199.0]]
    a, b = knee_interval(noisy, counts), knee_interval(noisy, counts)
    assert a == b and a["lo"] in (2, 4, 8, None) and 0.0 <= a["none_share"] <= 1.0
    assert knee_interval([[5.0], [20.0], [20.5]], counts) == {"knee": 4, "lo": 4, "hi": 4, "none_share": 0.0}
    # the statistics module's bootstrap, its count given or the one default
    one = knee_interval(noisy, counts, resamples=1)  # one resample: its knee is both ends
    assert one["lo"] == one["hi"] and one["none_share"] in (0.0, 1.0)
    assert knee_interval(noisy, counts, resamples=BOOTSTRAP) == a


def result(design, n, seed, per_hour, delivered, collisions=10):
    return {
        "experiment": "throughput",
        "condition": f"hall {design} {n}",
        "seed": seed,
        "summary": {
            "bags": {
                "per_hour": per_hour,
                "delivered": delivered,
                "waiting": 1,
                "utilisation": 0.5,
                "delivery_s": {"p50": 20.0, "p95": 40.0} if delivered else {"p50": None, "p95": None},
                "reroutes": 0,
            },
            "collisions": collisions,
            "collisions_per_distance": 0.01,
            "leaves": 0,
        },
    }


def test_congestion_loss_is_paired_with_the_seed_s_ghosts_and_a_run_without_deliveries_left_out():
    counts = [2, 4]
    ghosts = {
        "hall": {
            2: {"per_hour": [200.0, 100.0], "limit": 250.0},
            4: {"per_hour": [400.0, 400.0], "limit": 500.0},
        }
    }
    results = [
        result("reactive", 2, 1, 100.0, 10),
        result("reactive", 2, 2, 100.0, 10),
        result("reactive", 4, 1, 104.0, 30),
        result("reactive", 4, 2, 100.0, 10, collisions=50),
        result("cardinal", 2, 1, 0.0, 0),
        result("cardinal", 2, 2, 0.0, 0),
    ]
    fig = throughput_figures(results, ghosts, counts)
    rx = fig["scenarios"]["hall"]["designs"]["reactive"]["by_carts"]
    assert rx["2"]["loss"]["mean"] == pytest.approx((0.5 + 0.0) / 2)  # seed 1 against 200, seed 2 against 100
    assert rx["4"]["loss"]["mean"] == pytest.approx((0.74 + 0.75) / 2)
    assert rx["4"]["collisions_per_delivery"]["mean"] == pytest.approx((10 / 30 + 50 / 10) / 2)
    card = fig["scenarios"]["hall"]["designs"]["cardinal"]
    assert card["by_carts"]["2"]["runs_with_a_delivery"] == 0 and card["knee"]["knee"] is None
    assert card["by_carts"]["2"]["loss"]["mean"] == pytest.approx(1.0)
    assert fig["scenarios"]["hall"]["designs"]["reactive"]["knee"]["knee"] == 2  # 4 carts add 2%
    assert (
        "at the reactive controller's knee (2 carts) the cardinal learners deliver 0.0 [0.0, "
        "0.0] bags an hour, "
        "fewer than the reactive controller's 100.0 [100.0, 100.0]" in " ".join(fig["findings"])
    )


def test_contacts_stuck_carts_and_deadlocks_are_tabulated_per_simulated_hour(tmp_path):
    ghosts = {"hall": {2: {"per_hour": [200.0, 200.0], "limit": 250.0}}}
    jams = [
        {"sim_seconds": 300.0, "contacts": 500, "stuck_seconds": 30.0, "deadlocks": 1},
        {"sim_seconds": 300.0, "contacts": 700, "stuck_seconds": 10.0, "deadlocks": 3},
    ]
    results = [result("reactive", 2, 1, 100.0, 10), result("reactive", 2, 2, 100.0, 10)]
    for r, j in zip(results, jams):
        r["summary"].update(j)
    fig = throughput_figures(results, ghosts, [2])
    row = fig["scenarios"]["hall"]["designs"]["reactive"]["by_carts"]["2"]
    assert row["contacts_per_hour"]["mean"] == pytest.approx(600 * 12)
    assert row["stuck_seconds_per_hour"]["mean"] == pytest.approx(20 * 12)
    assert row["deadlocks_per_hour"]["mean"] == pytest.approx(2 * 12)
    fig["meta"] = {"repeats": 2, "duration": 300.0}
    write_report(tmp_path, fig, [])
    text = (tmp_path / "report.md").read_text()
    assert "| contacts per h | stuck cart-s per h | deadlocks per h |" in text
    assert "| 7200 [" in text and "| 24.0 [" in text
    # a result stored before the figures: n/a, not a failure
    old = throughput_figures([result("reactive", 2, 1, 100.0, 10)], ghosts, [2])
    assert old["scenarios"]["hall"]["designs"]["reactive"]["by_carts"]["2"]["deadlocks_per_hour"]["n"] == 0


def test_the_report_names_every_design_and_finite_figures_only(tmp_path):
    counts = [2]
    ghosts = {"hall": {2: {"per_hour": [200.0], "limit": 250.0}}}
    fig = throughput_figures([result("reactive", 2, 1, 100.0, 10)], ghosts, counts)
    fig["meta"] = {"repeats": 1, "duration": 30.0}
    write_report(tmp_path, fig, [])
    text = (tmp_path / "report.md").read_text()
    assert "### hall, reactive" in text and "nan" not in text.lower()
    assert f"a bootstrap of the seeds, {BOOTSTRAP:,} resamples" in text  # the count the figures used


@pytest.mark.process
def test_the_command_runs_a_small_experiment_and_writes_every_file(tmp_path):
    out = tmp_path / "tp"
    r = subprocess.run(
        fleet_cmd(
            "experiment",
            "throughput",
            "--scenario",
            "pier",
            "--counts",
            "2,3",
            "--repeats",
            "1",
            "--duration",
            "20",
            "--warmup",
            "10",
            "--jobs",
            "1",
            "--out",
            str(out),
            "--json",
        ),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    fig = json.loads(r.stdout)
    assert set(fig["scenarios"]["pier"]["designs"]) == set(CARRIERS)
    assert fig["scenarios"]["pier"]["ghosts"]["2"]["limit"] > 0
    for name in ("runs.csv", "figures.json", "report.md"):
        assert (out / name).exists(), name
    assert fig["meta"]["warmup"] == 10.0  # the learners started from their warm-up's tables
    assert len(list((out / "warmup" / "pier-cardinal-3" / "qtables").glob("agent-*.qtable"))) == 3
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * len(CARRIERS)
    bad = subprocess.run(
        fleet_cmd("experiment", "throughput", "--counts", "4,2", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "cart counts must be positive and ascending, got 4,2" in bad.stderr


def test_the_hall_s_heatmap_and_the_delivery_times_at_the_knee_are_drawn(tmp_path):
    # one recorded run of each design in the hall at the ghosts' knee, drawn as a heatmap of
    # where carts collided and waited; each design's delivery times (every seed's p50 and p95)
    from fleet.lab import throughput as tp

    fig = {
        "scenarios": {
            "hall": {
                "ghost_knee": {"knee": 2},
                "designs": {
                    "reactive": {"by_carts": {"2": {"delivery_seeds": [[12.0, 20.0], [14.5, 30.0]]}}},
                    "cardinal": {"by_carts": {"2": {"delivery_seeds": []}}},
                },
            }
        }
    }
    heat = tp.heatmap_runs(tmp_path, fig, 8.0, {}, 2)
    assert set(heat) == set(CARRIERS) and all((p / "run.mcap").exists() for p in heat.values())
    plt = tp.pyplot()
    made = tp._heatmap_plot(plt, tmp_path, heat, fig) + tp._delivery_plots(plt, tmp_path, fig)
    assert made == ["heatmap_hall.png", "delivery_hall.png"]
    assert all((tmp_path / m).stat().st_size > 10_000 for m in made)
    assert tp.heatmap_runs(tmp_path, {"scenarios": {}}, 8.0, {}, 1) == {}  # no hall: no heatmap


@pytest.mark.parametrize("learner, met", [(190.0, True), (155.0, False), (140.0, False)])
def test_the_goal_is_judged_at_the_ghosts_knee_against_the_ghosts_and_the_reactive_controller(learner, met):
    # ghosts: knee at 2 carts (4 add 1%); at 2, reactive 150 (loss 0.25); the learners 190
    # (loss 0.05, above the reactive with intervals apart: met), 155 (above the reactive, but
    # loss 0.225 > 0.2: not met), 140 (below the reactive: not met)
    counts = [2, 4]
    ghosts = {
        "hall": {
            2: {"per_hour": [200.0, 200.0], "limit": 250.0},
            4: {"per_hour": [202.0, 202.0], "limit": 500.0},
        }
    }
    results = [
        result(d, n, s, v, 10)
        for s in (1, 2)
        for d, n, v in (
            ("reactive", 2, 150.0),
            ("reactive", 4, 150.0),
            ("cardinal", 2, learner),
            ("cardinal", 4, learner),
        )
    ]
    fig = throughput_figures(results, ghosts, counts)
    goal = [x for x in fig["findings"] if "the goal" in x]
    assert len(goal) == 1 and ("is met" in goal[0]) == met and "(cardinal)" in goal[0]
    loss = 1 - learner / 200.0
    assert f"congestion loss {loss:.2f} [{loss:.2f}, {loss:.2f}]" in goal[0]
    assert "congestion loss at the knee" in " ".join(fig["findings"])


def test_designs_picks_the_carriers_run_and_a_bad_name_is_one_line(tmp_path):
    from fleet.lab.throughput import DESIGN_TEXT, run_throughput

    assert set(DESIGN_TEXT) == set(CARRIERS)
    from fleet.wire.errors import ConfigError

    fig = run_throughput(tmp_path / "r", ("hall",), (2,), 1, 10.0, designs=("reactive",))
    assert set(fig["scenarios"]["hall"]["designs"]) == {"reactive"} and fig["meta"]["designs"] == ["reactive"]
    assert not (tmp_path / "r" / "warmup").exists()  # no learner: no warm-up
    report = (tmp_path / "r" / "report.md").read_text()
    assert fig["meta"]["contact"] == "block" and "Contact: `block` (carts are solid" in report
    designs = next(line for line in report.splitlines() if line.startswith("Designs: "))
    assert "`reactive`, the controller" in designs and "`cardinal`" not in designs
    assert "Not run here: `angle-distance`, `cardinal`, `cardinal negotiation`" in report
    with pytest.raises(ConfigError, match="designs must be distinct names among reactive, "):
        run_throughput(tmp_path / "bad", ("hall",), (2,), 1, 10.0, designs=("reactive", "dijkstra"))
