"""The congestion experiment's conditions and figures (lab/congestion.py), on made-up results."""

import pytest

from fleet.lab.conditions import AREAS, CEILING_ONLY, COORDINATION, DESIGNS
from fleet.lab.conditions import conditions as experiment_conditions
from fleet.lab.conditions import congestion_conditions as conditions
from fleet.lab.congestion import BASELINE, congestion_figures, findings, write_report
from fleet.wire.learner_config import LearnerConfig, n_states_of
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig


def test_every_design_with_every_coordination_at_the_goal_s_area_and_the_learners_alone_elsewhere():
    conds = conditions()
    full = len(DESIGNS) * len(COORDINATION) + 1
    assert len(conds) == full + len(CEILING_ONLY) * (len(DESIGNS) + 1) == 39
    assert [c.name for c in experiment_conditions("congestion")] == [c.name for c in conds]
    for c in conds:
        spec = RunSpec(
            world=WorldConfig(**c.world, seed=1), learner=LearnerConfig(**c.learner)
        )  # valid together
        assert spec.world.n_agents == 25 and spec.world.n_obstacles == 250 and spec.world.wait_enabled
    by = {c.name: c for c in conds}
    assert n_states_of(by["23.4 cardinal-81 alone"].learner) == 81
    assert n_states_of(by["23.4 cardinal-8 steer"].learner) == 256
    assert (
        by["23.4 cardinal negotiation"].learner["negotiate"]
        and by["23.4 cardinal negotiation"].world["odometry"]
    )
    turn = by["23.4 cardinal turn rotating"].learner
    assert (turn["yield_by"], turn["priority"]) == ("turn", "rotating")
    assert (
        by["23.4 angle-distance steer"].learner["mediation"] == "steer"
        and by["23.4 angle-distance steer"].world["odometry"]
    )
    assert (
        by["23.4 cardinal intents"].learner["intents_ahead"] and by["23.4 cardinal intents"].world["odometry"]
    )
    assert "55 cardinal turn" not in by and "55 cardinal alone" in by and "100 random" in by
    assert (by["23.4 random"].world["width"], by["23.4 random"].world["height"]) == (584.0, 361.0)
    assert {pct for pct, _, _ in AREAS} == {"100", "55", "23.4"}


def fake(
    name: str, seed: int, agent: float, distance: float, leaves: int = 10, obstacle: float = 900.0
) -> dict:
    col = agent + obstacle
    return {
        "experiment": "congestion",
        "condition": name,
        "seed": seed,
        "summary": {
            "collisions": col,
            "agent_collisions": agent,
            "obstacle_collisions": obstacle,
            "collisions_per_distance": col / distance,
            "distance": distance,
            "leaves": leaves,
            "agents": 25,
            "sim_seconds": 300.0,
            "ticks": 37500,
            "agent_seconds": 7500.0,
            "cpu_seconds": 15.0,
            "negotiation": {"intents_sent": 100, "intents_heard": 200, "yields": 3},
        },
    }


def test_the_goal_counts_agent_caused_collisions_distance_and_leaves_seed_by_seed(tmp_path):
    results = []
    for seed in range(1, 6):
        results.append(fake(f"23.4 {BASELINE}", seed, 100.0 + seed, 1000.0 + seed))
        results.append(fake("23.4 cardinal-81 turn", seed, 40.0, 950.0 + seed))  # 0.4x, 0.95x distance
        results.append(fake("23.4 cardinal negotiation", seed, 20.0, 500.0))  # fewer, standing still
        results.append(fake("23.4 cardinal steer", seed, 10.0, 1000.0, leaves=30))  # fewer, by leaving
        results.append(fake("23.4 random", seed, 1.0, 5000.0))  # never the goal
    fig = congestion_figures(results)
    row = fig["by_area"]["23.4"]["cardinal-81 turn"]
    assert row["agent_ratio"]["mean"] == pytest.approx(40 / 103, 0.02)
    assert row["distance_ratio"]["mean"] == pytest.approx(0.95, 0.01) and row["leaves_ratio"]["mean"] == 1.0
    assert row["messages_per_agent_tick"]["mean"] == pytest.approx(300 / (7500 * 125))
    assert fig["ceiling"]["23.4"]["mean"] == pytest.approx(
        sum((100 + s) / (1000 + s) for s in range(1, 6)) / 5
    )
    g = fig["goal"]
    assert g["met"] and g["best"] == "cardinal-81 turn"  # the one that keeps its distance and does not leave
    assert any("cardinal-81 turn" in line for line in findings(fig))
    write_report(tmp_path, {**fig, "findings": findings(fig)}, [])
    assert "**met**" in (tmp_path / "report.md").read_text()
    # what coordination itself did: each design over the same learners alone
    own_results = results + [fake("23.4 cardinal-81 alone", seed, 80.0, 900.0 + seed) for seed in range(1, 6)]
    fig2 = congestion_figures(own_results)
    own = fig2["by_area"]["23.4"]["cardinal-81 turn"]["own"]
    assert own["agent_ratio"]["mean"] == pytest.approx(0.5) and own["distance_ratio"][
        "mean"
    ] == pytest.approx(sum((950.0 + s) / (900.0 + s) for s in range(1, 6)) / 5)
    assert (
        "own" not in fig2["by_area"]["23.4"]["cardinal-81 alone"]
        and fig2["goal_own"]["best"] == "cardinal-81 turn"
    )
    assert fig2["goal_own"]["met"]
    rest = [r for r in results if "cardinal-81" not in r["condition"]]
    g2 = congestion_figures(rest)["goal"]
    assert not g2["met"] and g2["best"] not in ("random", BASELINE)  # the closest attempt is still named
