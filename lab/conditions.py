"""What the lab runs: every experiment's conditions (a world and a learner configuration each),
its durations, and the congestion study's designs. Plain data; the experiments
(lab/experiment.py, lab/congestion.py) and the sweeps read it, and import nothing of each other."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fleet.wire.errors import ConfigError

__all__ = [
    "AREAS",
    "BEYOND",
    "CARRIERS",
    "CART_COUNTS",
    "CEILING_ONLY",
    "COORDINATION",
    "Condition",
    "DESIGNS",
    "DURATION",
    "EXPERIMENTS",
    "MEMORY_CONDITIONS",
    "MOVERS",
    "OTHER_LEARNERS",
    "QUICK",
    "QUICK_COUNTS",
    "RANDOM",
    "READINGS",
    "SCALES",
    "SCENARIOS",
    "WAIT_TICKS_1250_MS",
    "condition_of",
    "conditions",
    "congestion_conditions",
    "learns",
    "names_at",
    "scenario_tag",
    "scenario_world",
    "slug",
    "throughput_conditions",
]

EXPERIMENTS = ("border", "area", "approaches", "sensitivity")
#: Beyond the paper (its section 5.1: lab/congestion.py, lab/throughput.py); not part of ``all``.
BEYOND = ("congestion", "throughput")
RANDOM = 1.0

#: The paper's durations (simulated seconds) and the --quick ones.
DURATION = {
    "border": 600.0,
    "area": 300.0,
    "approaches": 300.0,
    "sensitivity": 300.0,
    "congestion": 300.0,
    "throughput": 300.0,
}
QUICK = {
    "border": 60.0,
    "area": 30.0,
    "approaches": 30.0,
    "sensitivity": 30.0,
    "congestion": 30.0,
    "throughput": 30.0,
}

#: The Wait duration that "1250 milliseconds" at 125 ticks per second would be (section 3.1
#: says both 10 ticks and 1250 ms: docs/paper.md, interpretation 13).
WAIT_TICKS_1250_MS = 156

#: The sensitivity experiment: each literal reading the code offers, against the default, on
#: the approaches experiment's set-up. name -> (world changes, learner changes, touches the
#: random policy too).
READINGS = {
    "surface": ({"distance": "surface"}, {}, True),
    "ties turn-left": ({}, {"ties": "turn-left"}, False),
    "respawn keep": ({"respawn_heading": "keep"}, {}, True),
}

#: The set-up values the paper leaves unstated (docs/paper.md), each doubled on the same set-up:
#: how much the absolute counts move with them (the report's "absolute counts depend on the
#: set-up", measured). name -> as READINGS.
SCALES = {
    "speed x2": ({"speed": 2.0}, {}, True),
    "radius x2": ({"obstacle_radius": 10.0}, {}, True),
    "spacing x2": ({"border_spacing": 40.0}, {}, True),
}
#: Everything the sensitivity experiment moves, in the order its report lists it.
MOVERS = {**READINGS, **SCALES}

#: The second and third learners (issue 14) beside the paper's SARSA, on both approaches.
OTHER_LEARNERS = ("q-learning", "expected-sarsa")

#: The approaches whose every process's memory a Zenoh fleet measures.
MEMORY_CONDITIONS = ("angle-distance", "cardinal", "angle-distance q-learning")

#: Table 2, with the middle row read as 884x561 (docs/paper.md, interpretation 17).
AREAS = (("100", 1184, 761), ("55", 884, 561), ("23.4", 584, 361))


@dataclass(frozen=True)
class Condition:
    experiment: str
    name: str
    world: dict = field(default_factory=dict)
    learner: dict = field(default_factory=dict)


def learns(c: Condition) -> bool:
    """Whether a condition's carts learn (every design but the reactive controller): the
    throughput experiment warms those up."""
    return c.learner.get("learner") != "reactive"


def conditions(experiment: str) -> list[Condition]:
    """The runs of one experiment, as the paper describes them (section 4)."""
    out = []
    if experiment == "border":
        # 25 agents, 250 obstacles, Wait disabled (a time-based benchmark), with and without border
        base = {"n_agents": 25, "n_obstacles": 250, "wait_enabled": False}
        for border in (True, False):
            tag = "border" if border else "no-border"
            out.append(Condition("border", tag, {**base, "border": border}, {"wait_enabled": False}))
            out.append(
                Condition(
                    "border",
                    f"{tag} random",
                    {**base, "border": border},
                    {"wait_enabled": False, "exploration": RANDOM},
                )
            )
    elif experiment == "area":
        # 25 agents, 250 obstacles "as in the previous experiment" (Wait disabled: section 5
        # says the agents "could only turn left or right or keep going straight")
        base = {"n_agents": 25, "n_obstacles": 250, "wait_enabled": False}
        for pct, w, h in AREAS:
            out.append(
                Condition(
                    "area", pct, {**base, "width": float(w), "height": float(h)}, {"wait_enabled": False}
                )
            )
            out.append(
                Condition(
                    "area",
                    f"{pct} random",
                    {**base, "width": float(w), "height": float(h)},
                    {"wait_enabled": False, "exploration": RANDOM},
                )
            )
        # and with Wait, as the approaches experiment runs (the largest mover of this curve)
        for pct, w, h in AREAS:
            on = {**base, "wait_enabled": True, "width": float(w), "height": float(h)}
            out.append(Condition("area", f"{pct} wait", on, {"wait_enabled": True}))
            out.append(
                Condition("area", f"{pct} wait random", on, {"wait_enabled": True, "exploration": RANDOM})
            )
        # and under the literal ties (Algorithm 1 scanning A' in the listed order: TurnLeft first),
        # both ways; the random policy never reads Q, so ties cannot change it
        for pct, w, h in AREAS:
            size = {"width": float(w), "height": float(h)}
            out.append(
                Condition(
                    "area", f"{pct} ties", {**base, **size}, {"wait_enabled": False, "ties": "turn-left"}
                )
            )
            out.append(
                Condition(
                    "area",
                    f"{pct} wait ties",
                    {**base, **size, "wait_enabled": True},
                    {"wait_enabled": True, "ties": "turn-left"},
                )
            )
    elif experiment == "approaches":
        # 20 agents, 200 obstacles, Wait enabled, default size
        base = {"n_agents": 20, "n_obstacles": 200, "wait_enabled": True}
        out.append(Condition("approaches", "angle-distance", base, {"approach": "angle-distance"}))
        out.append(Condition("approaches", "cardinal", base, {"approach": "cardinal"}))
        out.append(
            Condition(
                "approaches", "cardinal geometric", base, {"approach": "cardinal", "lookahead": "geometric"}
            )
        )
        # with r = 1 the policy never reads Q: one random fleet serves both approaches
        out.append(
            Condition("approaches", "random", base, {"approach": "angle-distance", "exploration": RANDOM})
        )
        # the paper's other Wait duration: 1250 ms at 125 Hz
        long_wait = {**base, "wait_ticks": WAIT_TICKS_1250_MS}
        tag = f"wait-{WAIT_TICKS_1250_MS}"
        out.append(
            Condition("approaches", f"angle-distance {tag}", long_wait, {"approach": "angle-distance"})
        )
        out.append(Condition("approaches", f"cardinal {tag}", long_wait, {"approach": "cardinal"}))
        out.append(
            Condition(
                "approaches",
                f"random {tag}",
                long_wait,
                {"approach": "angle-distance", "exploration": RANDOM},
            )
        )
        # other learners on the same worlds (the random policy is every learner's: r = 1 never reads Q)
        for lr in OTHER_LEARNERS:
            for approach in ("angle-distance", "cardinal"):
                out.append(
                    Condition("approaches", f"{approach} {lr}", base, {"approach": approach, "learner": lr})
                )
    elif experiment == "sensitivity":
        # the approaches experiment's set-up; its default conditions are the reference (the same
        # runs: run_experiments runs a configuration once, whichever experiments list it)
        base = {"n_agents": 20, "n_obstacles": 200, "wait_enabled": True}
        policies = (
            ("angle-distance", {"approach": "angle-distance"}),
            ("cardinal", {"approach": "cardinal"}),
            ("random", {"approach": "angle-distance", "exploration": RANDOM}),
        )
        for name, learner in policies:
            out.append(Condition("sensitivity", name, base, learner))
        for reading, (world, learner_changes, touches_random) in MOVERS.items():
            for name, learner in policies:
                if name == "random" and not touches_random:
                    continue  # r = 1 never reads Q: ties cannot change a random policy
                out.append(
                    Condition(
                        "sensitivity", f"{name} {reading}", {**base, **world}, {**learner, **learner_changes}
                    )
                )
    elif experiment == "congestion":
        out = congestion_conditions()
    else:
        raise ConfigError(
            f"experiment must be one of {', '.join(EXPERIMENTS + BEYOND)} or all, got {experiment!r}"
        )
    return out


#: The congestion study (lab/congestion.py). Its learners: design -> (the world's settings, the
#: learner's), the paper's two and the finer cardinal states of its further work.
DESIGNS = {
    "angle-distance": ({}, {"approach": "angle-distance"}),
    "cardinal": ({}, {"approach": "cardinal"}),
    "cardinal-8": ({}, {"approach": "cardinal", "partitions": 8}),
    "cardinal-81": ({}, {"approach": "cardinal", "levels": 3}),
}
#: ...and what coordinates them: name -> (the world's settings, the learner's). ``negotiation``
#: and ``mediator`` stop agents (a yield is a Wait; the mediator makes all but one of a jam
#: wait); ``turn``, ``turn rotating`` and ``steer`` keep them moving (a yield is a turn away, with
#: the lower id or a rotating rank first; the mediator heads a jam's agents toward free space);
#: ``intents`` is ``turn`` with the neighbours' intents in the learner's look-ahead (it learns
#: from them).
COORDINATION = {
    "alone": ({}, {}),
    "negotiation": ({"odometry": True}, {"negotiate": True}),
    "turn": ({"odometry": True}, {"negotiate": True, "yield_by": "turn"}),
    "turn rotating": ({"odometry": True}, {"negotiate": True, "yield_by": "turn", "priority": "rotating"}),
    "intents": ({"odometry": True}, {"negotiate": True, "yield_by": "turn", "intents_ahead": True}),
    "mediator": ({}, {"mediated": True}),
    "steer": ({"odometry": True}, {"mediated": True, "mediation": "steer"}),
}
#: At the other areas, the learners alone and the random policy: the ceiling (the share of
#: agent-caused collision steps) at each area, not every design.
CEILING_ONLY = ("100", "55")


def congestion_conditions() -> list[Condition]:
    """The congestion study's Conditions, area by area: every design with every coordination at
    23.4% of the area (the goal's), the designs alone at the others; the random policy at each."""
    out = []
    for pct, w, h in AREAS:
        base = {
            "n_agents": 25,
            "n_obstacles": 250,
            "wait_enabled": True,
            "width": float(w),
            "height": float(h),
        }
        for design, (dworld, dlearner) in DESIGNS.items():
            for coord, (cworld, clearner) in COORDINATION.items():
                if pct in CEILING_ONLY and coord != "alone":
                    continue
                out.append(
                    Condition(
                        "congestion",
                        f"{pct} {design} {coord}",
                        {**base, **dworld, **cworld},
                        {**dlearner, **clearner},
                    )
                )
        out.append(
            Condition("congestion", f"{pct} random", base, {"approach": "angle-distance", "exploration": 1.0})
        )
    return out


#: The throughput experiment (lab/throughput.py): who drives the carts. name -> (world changes,
#: learner changes). Every design runs with Wait on (a cart waits at a station's queue); the
#: learners start from the tables of a warm-up run (lab/throughput.py, ``--warmup``).
CARRIERS = {
    "reactive": ({}, {"learner": "reactive"}),
    "angle-distance": ({}, {"approach": "angle-distance", "goal": True}),
    "cardinal": ({}, {"approach": "cardinal", "goal": True}),
    "cardinal negotiation": ({"odometry": True}, {"approach": "cardinal", "goal": True, "negotiate": True}),
    # the congestion study's best coordination design (docs/results/congestion/report.md)
    "angle-distance negotiation": (
        {"odometry": True},
        {"approach": "angle-distance", "goal": True, "negotiate": True},
    ),
}
#: The fleet sizes of the throughput curve, and the --quick ones.
CART_COUNTS = (2, 4, 8, 16, 24, 32, 48, 64)
QUICK_COUNTS = (2, 4, 8)
#: The shipped scenarios (scenarios/*.toml) the throughput experiment runs by default.
SCENARIOS = ("open", "hall", "pier")


def scenario_world(scenario: str) -> dict:
    """The WorldConfig fields of a scenario (a shipped name or a file): its layout and its bags."""
    from fleet.wire.scenario import load_scenario  # lazy: imported at the CLI's start, kept light

    sc = load_scenario(scenario)
    if not sc.stations:
        raise ConfigError(f"{scenario}: the throughput experiment needs a scenario with stations")
    return sc.world_fields()


def scenario_tag(scenario: str) -> str:
    """A scenario's name in its conditions' names: a shipped one's, or its file's stem."""
    return Path(scenario).stem if str(scenario).endswith(".toml") else str(scenario)


def throughput_conditions(scenario: str, counts=CART_COUNTS, carriers=tuple(CARRIERS)) -> list[Condition]:
    """One Condition per carrier design and fleet size, named '<scenario> <design> <carts>'."""
    layout = scenario_world(scenario)
    tag = scenario_tag(scenario)
    out = []
    for design in carriers:
        dworld, dlearner = CARRIERS[design]
        for n in counts:
            out.append(
                Condition(
                    "throughput",
                    f"{tag} {design} {n}",
                    {**layout, **dworld, "n_agents": int(n), "wait_enabled": True},
                    dict(dlearner),
                )
            )
    return out


def names_at(pct: str) -> list[str]:
    coords = ["alone"] if pct in CEILING_ONLY else list(COORDINATION)
    return [f"{d} {c}" for d in DESIGNS for c in coords] + ["random"]


def condition_of(experiment: str, name: str) -> Condition | None:
    if experiment == "throughput":  # '<shipped scenario> <design> <carts>'
        tag, _, rest = name.partition(" ")
        design, _, n = rest.rpartition(" ")
        if tag not in SCENARIOS or design not in CARRIERS or not n.isdigit():
            return None
        return throughput_conditions(tag, (int(n),), (design,))[0]
    return next((c for c in conditions(experiment) if c.name == name), None)


def slug(text: str) -> str:
    return text.replace(" ", "-").replace(".", "_")
