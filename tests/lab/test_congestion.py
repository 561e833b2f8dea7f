"""The congestion experiment's conditions and figures (lab/congestion.py), on made-up results."""

import pytest

from fleet.lab.conditions import AREAS, COORDINATION, DESIGNS
from fleet.lab.conditions import conditions as experiment_conditions
from fleet.lab.conditions import congestion_conditions as conditions
from fleet.lab.congestion import BASELINE, congestion_figures, findings
from fleet.wire.learner_config import LearnerConfig, n_states_of
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig


def test_every_condition_the_issue_names_at_every_area_and_each_is_a_valid_run():
    conds = conditions()
    assert len(conds) == len(AREAS) * (len(DESIGNS) * len(COORDINATION) + 1) == 51
    assert [c.name for c in experiment_conditions("congestion")] == [c.name for c in conds]
    for c in conds:
        spec = RunSpec(world=WorldConfig(**c.world, seed=1), learner=LearnerConfig(**c.learner))  # valid together
        assert spec.world.n_agents == 25 and spec.world.n_obstacles == 250 and spec.world.wait_enabled
    by = {c.name: c for c in conds}
    assert n_states_of(by["23.4 cardinal-81 alone"].learner) == 81
    assert n_states_of(by["23.4 cardinal-sensor both"].learner) == 81
    assert by["55 cardinal negotiation"].learner["negotiate"] and by["55 cardinal negotiation"].world["odometry"]
    assert by["100 angle-distance mediator"].learner["mediated"]
    assert (by["23.4 random"].world["width"], by["23.4 random"].world["height"]) == (584.0, 361.0)


def fake(name: str, seed: int, cpd: float, distance: float) -> dict:
    return {"experiment": "congestion", "condition": name, "seed": seed,
            "summary": {"collisions": cpd * distance, "collisions_per_distance": cpd, "distance": distance,
                        "leaves": 0, "agents": 25, "sim_seconds": 300.0, "ticks": 37500, "agent_seconds": 7500.0,
                        "cpu_seconds": 15.0, "negotiation": {"intents_sent": 100, "intents_heard": 200, "yields": 3}}}


def test_the_figures_compare_each_condition_with_the_16_state_learners_seed_by_seed():
    results = []
    for seed in range(1, 6):
        results.append(fake(f"23.4 {BASELINE}", seed, 0.4, 1000.0 + seed))
        results.append(fake("23.4 cardinal-81 both", seed, 0.24, 950.0 + seed))      # 0.6x cpd, 0.95x distance
        results.append(fake("23.4 cardinal-sensor alone", seed, 0.2, 500.0))         # fewer collisions, standing still
        results.append(fake("23.4 random", seed, 0.1, 5000.0))                       # not a design: never the goal
    fig = congestion_figures(results)
    row = fig["by_area"]["23.4"]["cardinal-81 both"]
    assert row["cpd_ratio"]["mean"] == pytest.approx(0.6) and row["distance_ratio"]["mean"] == pytest.approx(0.95, 0.01)
    assert row["messages_per_agent_tick"]["mean"] == pytest.approx(300 / (7500 * 125))
    assert row["cpu_ms_per_agent_second"]["mean"] == pytest.approx(1000 * 15 / 25 / 300)
    g = fig["goal"]
    assert g["met"] and g["best"] == "cardinal-81 both"  # the one that also keeps 90% of the distance
    assert fig["by_area"]["23.4"][BASELINE]["cpd_ratio"]["mean"] == 1.0
    assert any("cardinal-81 both" in line for line in findings(fig))
    slow = [r for r in results if "cardinal-81" not in r["condition"]]
    g2 = congestion_figures(slow)["goal"]
    assert not g2["met"] and g2["best"] == "cardinal-sensor alone"  # the closest attempt is still named
