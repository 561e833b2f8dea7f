"""The options of `fleet run` (../shared/interface.md), defined once (``fleet.options``).

``SPEC`` defines the run (the world, the learners, the duration...): `fleet run` and `fleet
world` both take it and build the same RunSpec from it (``spec_of``). ``RUN`` adds what `fleet
run` does with a run: the transport, the dashboard, restarts. The world's, the monitor's and
the learner process's own options live beside their processes (``fleet.world.options``, ...).
"""

from __future__ import annotations

import sys
from pathlib import Path

from fleet.options import Option, zenoh_config_option
from fleet.wire.errors import ConfigError
from fleet.wire.learner_config import (
    APPROACHES,
    DEFAULTS,
    MEDIATIONS,
    PRIORITIES,
    YIELDS,
    LearnerConfig,
    reads_goal,
)
from fleet.wire.spec import RunSpec, new_run_id
from fleet.wire.world_config import (
    ALLOCATIONS,
    CONTACTS,
    DISTANCES,
    RESPAWN_HEADINGS,
    WorldConfig,
    parse_size,
)
from fleet.world.options import AGENT_TIMEOUT

__all__ = [
    "CLOCKS",
    "L",
    "MAX_CONFIG_BYTES",
    "PANELS",
    "RUN",
    "SCENARIO_SETS",
    "SPEC",
    "TRANSPORTS",
    "W",
    "apply_config_file",
    "check_choices",
    "check_output_file",
    "check_room",
    "scenario_layout",
    "spec_of",
]

CLOCKS = ("realtime", "lockstep")
TRANSPORTS = ("zenoh", "inproc")
#: Every default below is the configuration's own (WorldConfig's fields, LearnerConfig's
#: DEFAULTS, RunSpec's fields): one place each.
W, L = WorldConfig, DEFAULTS

SPEC = (
    Option(
        "--agents",
        int,
        None,
        help=f"Number of agents (default {W.n_agents}; with --scenario, the scenario's own fleet: its "
        "file's carts).",
    ),
    Option("--obstacles", int, W.n_obstacles, help="Random static obstacles (the border comes on top)."),
    Option("--approach", default=L["approach"], choices=APPROACHES, help="State discretisation."),
    Option(
        "--border",
        bool,
        W.border,
        negative="--no-border",
        help="The line of obstacles around the environment.",
    ),
    Option("--size", default=f"{W.width:g}x{W.height:g}", help="Environment size WxH in pixels."),
    Option("--duration", float, help="Simulated seconds to run (default: until Ctrl-C)."),
    Option("--seed", int, W.seed, help="Root seed: same seed and options, same run (in lockstep)."),
    Option(
        "--clock",
        default=RunSpec.clock,
        choices=CLOCKS,
        help="realtime: ticks on the wall clock at --tick-rate; lockstep: each tick waits for "
        "every live agent.",
    ),
    Option("--tick-rate", float, W.tick_rate, help="Ticks per simulated second."),
    Option(
        "--wait", bool, W.wait_enabled, negative="--no-wait", help="Whether the Wait action is available."
    ),
    Option(
        "--run", dest="run_id", help="The run's name: the prefix of every Zenoh key (default: a fresh id)."
    ),
    Option(
        "--exploration",
        float,
        L["exploration"],
        help="Random exploration factor r of Algorithm 1 (1.0: a random policy).",
    ),
    Option("--alpha", float, L["alpha"], help="SARSA learning rate (Table 1)."),
    Option("--gamma", float, L["gamma"], help="SARSA discount (Table 1)."),
    Option(
        "--lookahead",
        default=L["lookahead"],
        choices=("paper", "geometric"),
        help="The cardinal approach's next-state estimate.",
    ),
    Option(
        "--partitions",
        int,
        L["partitions"],
        help="Cardinal approach: sectors around the agent (the paper's 4; section 5.1).",
    ),
    Option(
        "--levels",
        int,
        L["levels"],
        help="Cardinal approach: levels per partition, 2 (presence: the paper's 16 states) "
        "or 3 (none, a few, many: 81 states with 4 partitions).",
    ),
    Option(
        "--few-max",
        int,
        L["few_max"],
        help="Cardinal approach with 3 levels: a partition of 1..N objects has a few, more "
        "many (docs/paper.md, interpretation 21).",
    ),
    Option(
        "--second-sensor",
        bool,
        help="A second sensor that tells other agents from obstacles: each cardinal "
        "partition also says whether an agent is among its objects (3 values per "
        "partition with 2 levels: 81 states).",
    ),
    Option(
        "--negotiate",
        bool,
        help="Agent-to-agent negotiation over Zenoh (agent/negotiation.py): each agent "
        "publishes its intent on its spatial cell's key and gives way to a neighbour "
        "of lower id in its path; the world sends each agent its odometry.",
    ),
    Option(
        "--intents-ahead",
        bool,
        help="Negotiation: each learner's look-ahead adds where its neighbours are "
        "expected next tick (from their intents) as obstacles, so that it learns "
        "from them (the state does not change).",
    ),
    Option(
        "--mediator",
        bool,
        help="A mediator process with the overview (fleet mediator): it watches the world's "
        "snapshots and tells the agents of a jam which one goes and which wait; the "
        "agents listen to it.",
    ),
    Option(
        "--goal",
        bool,
        help="Goal-directed learners (a --scenario's carts): each state also says in which of 8 "
        "sectors the cart's next waypoint is, and the reward adds potential-based "
        "shaping toward it (docs/paper.md 27).",
    ),
    Option(
        "--shaping", float, L["shaping"], help="Goal-directed learners: the weight of the shaping reward."
    ),
    Option(
        "--delivery-reward",
        float,
        L["delivery"],
        help="Goal-directed learners: the reward of the step that delivered a bag (0: none; "
        "docs/paper.md 27).",
    ),
    Option(
        "--mediation",
        default=L["mediation"],
        choices=MEDIATIONS,
        help="With --mediator: in a jam, one agent goes and the others wait (wait), or every agent of it is "
        "steered toward free space, straight out of the jam, and keeps moving (steer; the world sends "
        "each agent its odometry).",
    ),
    Option(
        "--claim-radius",
        float,
        L["claim_radius"],
        help="Negotiation: px within which a neighbour's claim makes an agent give way.",
    ),
    Option(
        "--cell-size",
        float,
        L["cell_size"],
        help="Negotiation: the side of a spatial cell (one key per cell), px.",
    ),
    Option(
        "--yield-by",
        default=L["yield_by"],
        choices=YIELDS,
        help="Negotiation: how an agent gives way, wait (Wait; TurnRight with Wait disabled) "
        "or turn (the turn "
        "away from the neighbour's path: it keeps moving).",
    ),
    Option(
        "--priority",
        default=L["priority"],
        choices=PRIORITIES,
        help="Negotiation: who gives way, to the lower id (id) or to a rank drawn afresh "
        "every --rotate-ticks "
        "ticks (rotating: nobody gives way for ever).",
    ),
    Option(
        "--rotate-ticks",
        int,
        L["rotate_ticks"],
        help="Negotiation with --priority rotating: ticks between new ranks.",
    ),
    Option("--speed", float, W.speed, help="Agent speed, pixels per tick."),
    Option(
        "--turn", float, W.turn_deg, help="Turn step of TurnLeft/TurnRight, degrees (it must divide 360)."
    ),
    Option("--wait-ticks", int, W.wait_ticks, help="Ticks a Wait freezes the agent."),
    Option("--sensor-range", float, W.sensor_range, help="Sensor range, pixels."),
    Option("--obstacle-radius", float, W.obstacle_radius, help="Radius of every obstacle, pixels."),
    Option("--agent-size", float, W.agent_size, help="Side of the square agents, pixels."),
    Option("--border-spacing", float, W.border_spacing, help="Distance between border obstacles, pixels."),
    Option(
        "--distance",
        default=W.distance,
        choices=DISTANCES,
        help="What sensed distances run to: centre (formulas 3 and 4: centre to centre) or surface "
        "(to the disc's edge, 0 inside).",
    ),
    Option(
        "--ties",
        default=L["ties"],
        choices=("keep-going", "turn-left"),
        help="Algorithm 1's ties: keep-going (KeepGoing scanned first) or turn-left (A' in "
        "the listed order).",
    ),
    Option(
        "--contact",
        default=None,
        choices=CONTACTS,
        help="What a cart meets: pass (the paper's world: collisions are counted, carts move through "
        "one another) or block (carts are discs that cannot pass through obstacles, walls, the "
        'border or one another: docs/baggage.md, "Contact"). Default: pass, or the scenario\'s '
        '(block unless its file says contact = "pass").',
    ),
    Option(
        "--stuck-after",
        float,
        W.stuck_s,
        dest="stuck_after",
        help="Seconds a cart must stand to count: a cart with a task that has not moved for longer is "
        "stuck, carts blocked by one another for longer are a deadlock (figures only: docs/formats.md, "
        '"Contacts, stuck carts and deadlocks").',
    ),
    Option(
        "--respawn-heading",
        default=W.respawn_heading,
        choices=RESPAWN_HEADINGS,
        help="After a leave the agent is put back at its start: with its start heading, or "
        "keeping its heading.",
    ),
    Option(
        "--learner",
        default=None,
        help="The learning algorithm: sarsa (the paper's), q-learning, expected-sarsa, reactive (the "
        "baggage carts' controller with no learning), or module:Class, a plug-in of the learner "
        "interface (docs/learners.md). Default: sarsa; with --scenario and without --goal, reactive "
        "(the design that delivers bags: docs/baggage.md).",
    ),
    Option("--qtables", Path, help="Start each learner from DIR/agent-<id>.qtable when present."),
    Option(
        "--checkpoint-every",
        int,
        RunSpec.checkpoint_every,
        help="Ticks between checkpoints (Q-tables, and the world's).",
    ),
    Option("--out", Path, help="Where the run's files go (default runs/<run id>)."),
    Option(
        "--scenario",
        Path,
        help="A scenario file (TOML, docs/formats.md; e.g. scenarios/hall.toml): the "
        "world's size, random obstacles, border and walls, its stations and lanes.",
    ),
    Option(
        "--allocation",
        default="nearest",
        choices=ALLOCATIONS,
        help="How a --scenario's bags go to carts: nearest (each pickup station calls its "
        "oldest bag on its own "
        "key, idle carts answer with their distance, the nearest gets it) or mediator (the mediator process, "
        "with the overview, gives every waiting bag, oldest first, to the nearest idle cart).",
    ),
)

#: The options a scenario file sets (with --scenario, giving one of them is an error).
SCENARIO_SETS = {
    "size": "world.size",
    "obstacles": "world.obstacles",
    "border": "world.border",
    "border_spacing": "world.spacing",
}

RUN = (
    Option(
        "--transport",
        default=RunSpec.transport,
        choices=TRANSPORTS,
        help="zenoh: separate OS processes over Zenoh; inproc: the same code in one process.",
    ),
    Option("--listen", help="Where the world's Zenoh session listens (default tcp/127.0.0.1:<free port>)."),
    Option("--json", bool, dest="as_json", help="Print the final summary as one JSON object on stdout."),
    Option(
        "--dashboard",
        bool,
        True,
        negative="--no-dashboard",
        help="Serve the live dashboard (zenoh transport).",
    ),
    Option("--port", int, 0, help="The dashboard's port on 127.0.0.1 (0: a free one, printed at start)."),
    Option(
        "--dashboard-token",
        help="The dashboard's secret token (default: a fresh one per run, printed in its "
        "address as ?token=...).",
    ),
    Option("--read-only", bool, help="The dashboard shows the fleet but takes no commands."),
    Option("--progress", bool, True, negative="--no-progress", help="Show progress on stderr."),
    Option(
        "--record",
        bool,
        help="Record the run to <out>/run.mcap (snapshots, events, commands, reports, "
        "checkpoints) for `fleet replay` and `fleet video`; needs the record extra.",
    ),
    Option(
        "--restart",
        bool,
        True,
        negative="--no-restart",
        help="Restart a process that dies (with back-off; it resumes from its checkpoint).",
    ),
    AGENT_TIMEOUT,
    Option(
        "--agents-per-process",
        int,
        1,
        help="Learners per agent process: 1 is one onboard computer per agent; K > 1 runs learner hosts of K "
        "learners, one batched message each way per host per tick.",
    ),
    Option(
        "--batch",
        default="auto",
        choices=("auto", "on", "off"),
        help="Step the learners of one process (in process, or a learner host's) together "
        "with numpy, bit for "
        "bit the same: auto (from 32 learners, where supported), on, off.",
    ),
    Option(
        "--monitor-nice",
        int,
        0,
        help="Lower the CPU priority of the monitor's aggregating thread by N (0-19), so that on a shared "
        "machine the world and the learners are scheduled first (its Zenoh threads keep theirs).",
    ),
    zenoh_config_option(),
    Option(
        "--config",
        Path,
        help='A TOML file of these options by name (agents = 50, approach = "cardinal", '
        "dashboard = false); options on the command line win.",
    ),
)


#: The help's panels (`fleet run --help`), by option: what it sets.
PANELS = {
    **dict.fromkeys(
        (
            "--agents",
            "--obstacles",
            "--size",
            "--border",
            "--seed",
            "--tick-rate",
            "--wait",
            "--speed",
            "--turn",
            "--wait-ticks",
            "--sensor-range",
            "--obstacle-radius",
            "--agent-size",
            "--border-spacing",
            "--distance",
            "--respawn-heading",
            "--contact",
            "--stuck-after",
            "--second-sensor",
            "--scenario",
            "--allocation",
        ),
        "World",
    ),
    **dict.fromkeys(
        (
            "--approach",
            "--alpha",
            "--gamma",
            "--exploration",
            "--learner",
            "--lookahead",
            "--ties",
            "--partitions",
            "--levels",
            "--few-max",
            "--qtables",
            "--checkpoint-every",
            "--goal",
            "--shaping",
            "--delivery-reward",
        ),
        "Learner",
    ),
    **dict.fromkeys(
        (
            "--negotiate",
            "--claim-radius",
            "--cell-size",
            "--yield-by",
            "--priority",
            "--rotate-ticks",
            "--intents-ahead",
            "--mediator",
            "--mediation",
        ),
        "Coordination",
    ),
    **dict.fromkeys(
        (
            "--transport",
            "--clock",
            "--duration",
            "--run",
            "--listen",
            "--agent-timeout",
            "--restart",
            "--agents-per-process",
            "--batch",
            "--monitor-nice",
            "--zenoh-config",
            "--join-timeout",
            "--config",
        ),
        "Fleet",
    ),
    **dict.fromkeys(("--dashboard", "--port", "--dashboard-token", "--read-only"), "Dashboard"),
    **dict.fromkeys(("--out", "--json", "--progress", "--record"), "Output"),
}


def check_output_file(path: Path, option: str) -> None:
    """ConfigError (one line) unless ``path`` names a file this process can write (a new one,
    its folders made, or a regular file), tried before any work is done (a new file is left
    empty, for the work to fill)."""
    if str(path) in ("", "."):
        raise ConfigError(f"{option} needs a file name")
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a directory: name a file in it")
    if path.exists() and not path.is_file():
        raise ConfigError(f"{option} {path}: not a regular file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):  # (appends nothing: an existing file is kept until the work replaces it)
            pass
    except OSError as e:
        raise ConfigError(f"{option} {path}: cannot write it ({e.strerror or e})") from None


def spec_of(v: dict, transport: str = "zenoh"):
    """The RunSpec of ``SPEC``'s values (by dest); ConfigError if a value is bad."""

    width, height = parse_size(v["size"])
    layout = dict(
        width=float(width),
        height=float(height),
        n_obstacles=v["obstacles"],
        border=v["border"],
        border_spacing=v["border_spacing"],
    )
    carts = None
    if v.get("scenario") is not None:
        layout = scenario_layout(v)
        carts = layout.pop("carts")
    # a scenario's run without --agents is its own fleet; without --learner (and --goal) the
    # design that delivers (the reactive controller: docs/baggage.md)
    agents = v["agents"] if v["agents"] is not None else (carts or W.n_agents)
    learner_name = v["learner"]
    if learner_name is None:
        learner_name = "reactive" if carts is not None and not v["goal"] else L["learner"]
    # --contact given wins; else the scenario's (block unless its file says pass); else pass
    scenario_contact = layout.pop("contact", W.contact)
    contact = scenario_contact if v["contact"] is None else v["contact"]
    world = WorldConfig(
        **layout,
        n_agents=agents,
        obstacle_radius=v["obstacle_radius"],
        agent_size=v["agent_size"],
        speed=v["speed"],
        turn_deg=v["turn"],
        wait_ticks=v["wait_ticks"],
        wait_enabled=v["wait"],
        sensor_range=v["sensor_range"],
        tick_rate=v["tick_rate"],
        seed=v["seed"],
        distance=v["distance"],
        respawn_heading=v["respawn_heading"],
        contact=contact,
        stuck_s=v["stuck_after"],
        second_sensor=v["second_sensor"],
        odometry=v["negotiate"] or v["mediation"] == "steer",
        allocation=v["allocation"],
    )
    learner = LearnerConfig(
        approach=v["approach"],
        exploration=v["exploration"],
        alpha=v["alpha"],
        gamma=v["gamma"],
        lookahead=v["lookahead"],
        wait_enabled=v["wait"],
        ties=v["ties"],
        learner=learner_name,
        partitions=v["partitions"],
        levels=v["levels"],
        few_max=v["few_max"],
        second_sensor=v["second_sensor"],
        negotiate=v["negotiate"],
        claim_radius=v["claim_radius"],
        cell_size=v["cell_size"],
        mediated=v["mediator"],
        yield_by=v["yield_by"],
        priority=v["priority"],
        rotate_ticks=v["rotate_ticks"],
        mediation=v["mediation"],
        goal=v["goal"],
        shaping=v["shaping"],
        intents_ahead=v["intents_ahead"],
        delivery=v["delivery_reward"],
    )
    if reads_goal(learner) and not world.scenario:
        raise ConfigError(
            f"{'--goal' if learner.goal else '--learner ' + learner.learner} needs a --scenario with "
            "stations (the goal is a bag's pickup or dropoff)"
        )
    from fleet.agent.learner import learner_class  # lazy: imported at the CLI's start, kept light

    learner_class(learner.learner)  # a learner that cannot be loaded: one line, before anything starts
    return RunSpec(
        world=world,
        learner=learner,
        run=v["run_id"] or new_run_id(),
        duration=v["duration"],
        clock=v["clock"],
        transport=transport,
        out=v["out"],
        qtables_in=v["qtables"],
        checkpoint_every=v["checkpoint_every"],
    )


def scenario_layout(v: dict) -> dict:
    """The WorldConfig fields the scenario file ``v["scenario"]`` sets, and its ``carts``;
    ConfigError (one line) for a bad file, or for an option of those set to other than its
    default beside it."""
    from fleet.wire.scenario import load_scenario  # lazy: imported at the CLI's start, kept light

    defaults = {o.dest: o.default for o in SPEC}
    for dest, field in SCENARIO_SETS.items():
        if v[dest] != defaults[dest]:
            raise ConfigError(
                f"--{dest.replace('_', '-')} and --scenario: the scenario sets it ({field} in "
                f"{v['scenario']})"
            )
    sc = load_scenario(v["scenario"])
    return {**sc.world_fields(), "carts": sc.carts}


def check_room(world) -> None:
    """A fleet of more agents than free spots can exist for in its area: ConfigError, one line,
    before anything starts (``World.check_room``); more than the obstacles leave room for: a
    warning on stderr (the world is crowded: some agents start close to obstacles)."""

    from fleet.world.sim import World  # lazy: imported at the CLI's start, kept light

    w = World(world, agent_ids=[])
    w.check_room(world.n_agents)
    room = w.room_for_agents() if world.n_obstacles else world.n_agents
    if world.n_agents > room:
        sys.stderr.write(
            f"fleet: warning: crowded: at most {room} of the {world.n_agents} agents can get a spot "
            f"{2 * world.collision_distance:g} px clear of every obstacle; the others start closer\n"
        )


#: The largest configuration file `--config` reads.
MAX_CONFIG_BYTES = 256 << 10


def apply_config_file(options, values: dict, path: Path, given: set[str]) -> dict:
    """``values`` with the settings of the TOML file ``path`` (``agents = 50``, ``approach =
    "cardinal"``, ``no-dashboard = true``...: the options' own names, without the dashes) for
    every option not ``given`` on the command line (the command line wins). ConfigError, one
    line, for an unreadable file, an unknown name or a value of the wrong type."""
    from fleet.wire.toml import read_toml  # lazy: imported at the CLI's start, kept light

    data = read_toml(path, MAX_CONFIG_BYTES, "--config")
    by_name = {}
    for o in options:
        by_name[o.name.lstrip("-")] = (o, True)
        if o.negative:
            by_name[o.negative.lstrip("-")] = (o, False)
    out = dict(values)
    for key, v in data.items():
        if key not in by_name or key == "config":
            raise ConfigError(f"--config {path}: {key!r} is not an option of this command")
        o, positive = by_name[key]
        if o.dest in given:
            continue  # (the command line wins)
        out[o.dest] = _config_value(o, v, positive, path, key)
    check_choices(options, out)
    return out


def _config_value(o, v, positive: bool, path: Path, key: str):
    bad = ConfigError(f"--config {path}: {key} = {v!r} is not {_kind(o)}")
    if o.type is bool:
        if not isinstance(v, bool):
            raise bad
        return v if positive else not v
    if o.repeat:
        vals = v if isinstance(v, list) else [v]
        return [_config_value(Option(o.name, o.type), x, True, path, key) for x in vals]
    if o.type is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise bad
        return v
    if o.type is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad
        return float(v)
    if not isinstance(v, str):
        raise bad
    return Path(v) if o.type is Path else v


def _kind(o) -> str:
    return {bool: "true or false", int: "a whole number", float: "a number", Path: "a path"}.get(
        o.type, "a string"
    )


def check_choices(options, values: dict) -> None:
    """A value outside its option's choices: ConfigError naming the option and the choices."""
    for o in options:
        if o.choices and values.get(o.dest) is not None and values[o.dest] not in o.choices:
            raise ConfigError(f"{o.name} must be one of {', '.join(o.choices)}, got {values[o.dest]!r}")
