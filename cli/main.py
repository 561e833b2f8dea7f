"""`fleet`: the command line (../shared/interface.md). It parses options, builds a RunSpec
and calls a runner; bad input exits 2 with one line and no traceback."""

from __future__ import annotations

import json
import signal
import sys
import threading
from enum import Enum
from pathlib import Path
from typing import Optional

import typer
from fleet.wire.errors import FleetError, RunError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="fleet: autonomous agents learning obstacle avoidance with tabular SARSA, "
         "one onboard computer per agent, over Zenoh.",
)


class Approach(str, Enum):
    angle_distance = "angle-distance"
    cardinal = "cardinal"


class Clock(str, Enum):
    realtime = "realtime"
    lockstep = "lockstep"


class Transport(str, Enum):
    zenoh = "zenoh"
    inproc = "inproc"


class Lookahead(str, Enum):
    paper = "paper"
    geometric = "geometric"


class Distance(str, Enum):
    centre = "centre"
    surface = "surface"


class Ties(str, Enum):
    keep_going = "keep-going"
    turn_left = "turn-left"


class RespawnHeading(str, Enum):
    start = "start"
    keep = "keep"


def _stop_event() -> threading.Event:
    """SIGINT and SIGTERM set an event; the runners finish the tick and shut down."""
    stop = threading.Event()

    def handler(signum, frame):  # noqa: ARG001
        if stop.is_set():  # a second Ctrl-C: give up at once
            raise KeyboardInterrupt
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


_SPEC_ARGS = ("agents", "obstacles", "approach", "border", "size", "duration", "seed", "clock", "tick_rate",
              "wait", "transport", "run_id", "exploration", "alpha", "gamma", "lookahead", "speed", "turn",
              "wait_ticks", "sensor_range", "obstacle_radius", "agent_size", "border_spacing", "qtables",
              "checkpoint_every", "out", "distance", "ties", "respawn_heading")


def _spec(agents, obstacles, approach, border, size, duration, seed, clock, tick_rate, wait, transport, run_id,
          exploration, alpha, gamma, lookahead, speed, turn, wait_ticks, sensor_range, obstacle_radius,
          agent_size, border_spacing, qtables, checkpoint_every, out, distance=Distance.centre,
          ties=Ties.keep_going, respawn_heading=RespawnHeading.start):
    """A RunSpec from the options of `fleet run` / `fleet world` (validated; ConfigError if bad)."""
    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.spec import RunSpec, new_run_id
    from fleet.wire.world_config import WorldConfig, parse_size

    width, height = parse_size(size)
    world = WorldConfig(
        width=float(width), height=float(height), n_obstacles=obstacles, n_agents=agents,
        border=border, border_spacing=border_spacing, obstacle_radius=obstacle_radius,
        agent_size=agent_size, speed=speed, turn_deg=turn, wait_ticks=wait_ticks,
        wait_enabled=wait, sensor_range=sensor_range, tick_rate=tick_rate, seed=seed,
        distance=distance.value, respawn_heading=respawn_heading.value,
    )
    learner = LearnerConfig(approach=approach.value, exploration=exploration, alpha=alpha,
                            gamma=gamma, lookahead=lookahead.value, wait_enabled=wait, ties=ties.value)
    return RunSpec(world=world, learner=learner, run=run_id or new_run_id(), duration=duration,
                   clock=clock.value, transport=transport.value, out=out, qtables_in=qtables,
                   checkpoint_every=checkpoint_every)


def _log_to_stderr() -> None:
    import logging

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")


def _emit(summary: dict, as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        sys.stdout.flush()
        return
    rss = summary.get("rss_mb", {})
    lines = [
        f"run {summary['run']}  {summary['approach']}  {summary['agents']} agents  "
        f"{summary['obstacles']} obstacles  {summary.get('transport', '')} {summary.get('clock', '')}",
        f"  {summary['ticks']} ticks = {summary['sim_seconds']:g} s simulated in {summary['wall_seconds']:g} s wall",
        f"  collisions {summary['collisions']}  (events {summary['collision_events']})  "
        f"leaves {summary['leaves']}  distance {summary['distance']:.0f} px",
        f"  collisions per distance {summary['collisions_per_distance']:.4f}  "
        f"deadline misses {summary['deadline_misses']}",
        f"  processes {summary['processes']}  peak RSS MiB: world {rss.get('world')}  "
        f"monitor {rss.get('monitor')}  agent max {rss.get('agent_max')}",
        f"  digest {summary['digest']}",
        f"  files in {summary.get('out')}",
    ]
    sys.stdout.write("\n".join(lines) + "\n")


@app.callback()
def _group() -> None:
    """fleet: autonomous agents learning obstacle avoidance with tabular SARSA."""


@app.command()
def run(
    agents: int = typer.Option(25, "--agents", help="Number of agents."),
    obstacles: int = typer.Option(250, "--obstacles", help="Random static obstacles (the border comes on top)."),
    approach: Approach = typer.Option(Approach.angle_distance, "--approach", help="State discretisation."),
    border: bool = typer.Option(True, "--border/--no-border", help="The line of obstacles around the environment."),
    size: str = typer.Option("1184x761", "--size", help="Environment size WxH in pixels."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Simulated seconds to run (default: until Ctrl-C)."),
    seed: int = typer.Option(0, "--seed", help="Root seed: same seed and options, same run (in lockstep)."),
    clock: Clock = typer.Option(Clock.realtime, "--clock", help="realtime: fixed tick rate; lockstep: each tick waits for every live agent."),
    tick_rate: float = typer.Option(125.0, "--tick-rate", help="Ticks per simulated second."),
    wait: bool = typer.Option(True, "--wait/--no-wait", help="Whether the Wait action is available."),
    transport: Transport = typer.Option(Transport.zenoh, "--transport", help="zenoh: separate OS processes; inproc: one process."),
    run_id: Optional[str] = typer.Option(None, "--run", help="The run's name: prefix of every Zenoh key (default: fresh id)."),
    listen: Optional[str] = typer.Option(None, "--listen", help="Where the world's Zenoh session listens (default tcp/127.0.0.1:<free port>)."),
    exploration: float = typer.Option(0.038, "--exploration", help="Random exploration factor r of Algorithm 1 (1.0: random policy)."),
    alpha: float = typer.Option(1.0, "--alpha", help="SARSA learning rate (Table 1)."),
    gamma: float = typer.Option(0.8, "--gamma", help="SARSA discount (Table 1)."),
    lookahead: Lookahead = typer.Option(Lookahead.paper, "--lookahead", help="The cardinal approach's next-state estimate."),
    speed: float = typer.Option(1.0, "--speed", help="Agent speed, pixels per tick."),
    turn: float = typer.Option(10.0, "--turn", help="Turn step of TurnLeft/TurnRight, degrees."),
    wait_ticks: int = typer.Option(10, "--wait-ticks", help="Ticks a Wait freezes the agent."),
    sensor_range: float = typer.Option(100.0, "--sensor-range", help="Sensor range, pixels."),
    obstacle_radius: float = typer.Option(5.0, "--obstacle-radius", help="Radius of every obstacle, pixels."),
    agent_size: float = typer.Option(10.0, "--agent-size", help="Side of the square agents, pixels."),
    border_spacing: float = typer.Option(20.0, "--border-spacing", help="Distance between border obstacles, pixels."),
    distance: Distance = typer.Option(Distance.centre, "--distance", help="What sensed distances run to: centre (formulas 3 and 4: centre to centre) or surface (to the disc's edge, 0 inside)."),
    ties: Ties = typer.Option(Ties.keep_going, "--ties", help="Algorithm 1's ties: keep-going (KeepGoing scanned first) or turn-left (A' in the listed order, literally)."),
    respawn_heading: RespawnHeading = typer.Option(RespawnHeading.start, "--respawn-heading", help="After a leave the agent is put back at its start: with its start heading, or keeping its heading."),
    qtables: Optional[Path] = typer.Option(None, "--qtables", help="Start each learner from DIR/agent-<id>.qtable when present."),
    checkpoint_every: int = typer.Option(1250, "--checkpoint-every", help="Ticks between Q-table checkpoints."),
    out: Optional[Path] = typer.Option(None, "--out", help="Where the run's files go (default runs/<run id>)."),
    as_json: bool = typer.Option(False, "--json", help="Print the final summary as one JSON object on stdout."),
    dashboard: bool = typer.Option(True, "--dashboard/--no-dashboard", help="Serve the live dashboard (zenoh transport)."),
    port: int = typer.Option(0, "--port", help="The dashboard's port on 127.0.0.1 (0: a free one, printed at start)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress on stderr."),
    restart: bool = typer.Option(True, "--restart/--no-restart", help="Restart an agent process that dies (with back-off; it resumes from its checkpoint)."),
    agent_timeout: float = typer.Option(2.0, "--agent-timeout", help="Lockstep: seconds to wait for a live agent that does not answer (then it is not waited on until it answers)."),
    agents_per_process: int = typer.Option(1, "--agents-per-process", help="Learners per agent process: 1 is one onboard computer per agent; K > 1 runs learner hosts of K learners, one batched message each way per host per tick."),
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="A Zenoh configuration file every process of the fleet starts from (transport settings such as lowlatency; fleet sets the mode and endpoints)."),
) -> None:
    """Run a whole fleet on this machine (world + monitor + one learner per agent)."""
    spec = _spec(**{k: v for k, v in locals().items() if k in _SPEC_ARGS})
    if agents_per_process < 1:
        raise FleetError(f"--agents-per-process must be at least 1, got {agents_per_process}")
    if spec.world.n_agents < 1:
        raise FleetError(f"--agents must be at least 1 for a run (a `fleet world` may start empty), got {spec.world.n_agents}")
    if not agent_timeout > 0:
        raise FleetError(f"--agent-timeout must be positive, got {agent_timeout}")
    if not (0 <= port <= 65535):
        raise FleetError(f"--port must be in 0-65535, got {port}")
    if zenoh_config is not None:
        if spec.transport == "inproc":
            raise FleetError("--zenoh-config needs --transport zenoh")
        from fleet.wire.transport import make_config
        make_config("router", config_file=str(zenoh_config))  # a missing or invalid file: one line, now
    spec.check_out_free()
    stop = _stop_event()
    if spec.transport == "inproc":
        from fleet.cli.inproc import run_inproc
        summary = run_inproc(spec, stop, progress=progress)
    else:
        from fleet.cli.fleet import run_fleet
        summary = run_fleet(spec, listen=listen, stop=stop, progress=progress,
                            dashboard_port=port if dashboard else None, restart=restart,
                            agent_timeout=agent_timeout, agents_per_process=agents_per_process,
                            zenoh_config=str(zenoh_config) if zenoh_config is not None else None)
    _emit(summary, as_json)


def _world_command(**kw) -> None:
    """Run only the world process (router), for fleets spread over several machines."""
    from fleet.wire.transport import make_config
    from fleet.world.node import run as run_world

    listen, zenoh_config = kw.pop("listen"), kw.pop("zenoh_config")
    join_timeout, agent_timeout, as_json = kw.pop("join_timeout"), kw.pop("agent_timeout"), kw.pop("as_json")
    resume, wait_monitor = kw.pop("resume"), kw.pop("wait_monitor")
    spec = _spec(transport=Transport.zenoh, **{k: kw.get(k) for k in _SPEC_ARGS if k != "transport"})
    conf = make_config("router", listen=[listen] if listen else None, config_file=zenoh_config)
    _log_to_stderr()
    sys.stderr.write(f"fleet world: run {spec.run}, listening on {listen}, expecting {spec.world.n_agents} agents\n")
    stop = _stop_event()
    done = run_world(spec, conf, stop, join_timeout, agent_timeout, resume, wait_monitor)
    if as_json:
        sys.stdout.write(json.dumps({"run": spec.run, **done}) + "\n")
    else:
        sys.stdout.write(f"world {spec.run}: {done['t']} ticks, {done['reason']}, deadline misses {done['late']}\n")


def _register_world() -> None:
    import inspect

    skip = {"transport", "dashboard", "port", "progress", "listen", "as_json", "restart", "agent_timeout",
            "agents_per_process", "zenoh_config"}
    base = [p for n, p in inspect.signature(run).parameters.items() if n not in skip]
    K = inspect.Parameter.KEYWORD_ONLY
    extra = [
        inspect.Parameter("listen", K, annotation=str, default=typer.Option(
            "tcp/127.0.0.1:7447", "--listen", help="Where the world listens; tcp/0.0.0.0:7447 to accept other hosts.")),
        inspect.Parameter("zenoh_config", K, annotation=Optional[Path], default=typer.Option(
            None, "--zenoh-config", help="A full Zenoh configuration file (routers, TLS, authentication).")),
        inspect.Parameter("join_timeout", K, annotation=float, default=typer.Option(
            60.0, "--join-timeout", help="Seconds to wait for the expected agents before starting with those alive.")),
        inspect.Parameter("agent_timeout", K, annotation=float, default=typer.Option(
            2.0, "--agent-timeout", help="Lockstep: seconds to wait for a live agent that does not answer.")),
        inspect.Parameter("as_json", K, annotation=bool, default=typer.Option(
            False, "--json", help="Print the world's final figures as JSON.")),
        inspect.Parameter("resume", K, annotation=bool, default=typer.Option(
            False, "--resume", help="Continue from the world's checkpoint in --out (world-state.msgpack), if any.")),
        inspect.Parameter("wait_monitor", K, annotation=bool, default=typer.Option(
            False, "--wait-monitor", help="The first tick also waits for a monitor (within --join-timeout), "
                                          "so that its figures cover every tick.")),
    ]
    params = [p.replace(kind=K) for p in base] + extra
    _world_command.__signature__ = inspect.Signature(params)
    hints = dict(run.__annotations__)
    hints.update({"listen": str, "zenoh_config": Optional[Path], "join_timeout": float,
                  "agent_timeout": float, "as_json": bool, "resume": bool,
                  "wait_monitor": bool})
    _world_command.__annotations__ = hints
    app.command("world", help=_world_command.__doc__)(_world_command)


_register_world()


@app.command()
def agent(
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint, e.g. tcp/HOST:7447 (repeatable)."),
    run_id: str = typer.Option(..., "--run", help="The run's id (printed by `fleet world`)."),
    agent_id: Optional[int] = typer.Option(None, "--id", help="This agent's id (one learner, one lean process)."),
    ids: Optional[str] = typer.Option(None, "--ids", help="Run a learner host instead: the agent ids it carries, e.g. 0-249 or 0-9,20."),
    host_id: Optional[str] = typer.Option(None, "--host-id", help="With --ids: the host's id (default h<lowest id>)."),
    batch: str = typer.Option("auto", "--batch", help="With --ids: step the learners with numpy: auto (from 32 learners, where supported), on, off."),
    checkpoint_dir: Path = typer.Option(Path("."), "--checkpoint-dir", help="Where agent-<id>.qtable is kept."),
    no_resume: bool = typer.Option(False, "--no-resume", help="Start afresh instead of resuming from the checkpoint."),
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="A full Zenoh configuration file."),
    connect_timeout: float = typer.Option(10.0, "--connect-timeout", help="Seconds to reach the world at start."),
) -> None:
    """Run one learner (an onboard computer), or with --ids a learner host, that joins a world.

    The learner runs in a fresh, lean process (no numpy, no typer): this command replaces
    itself with `python -m agent.node` (or `python -m host.node` for --ids).
    """
    import os

    from fleet.wire.keys import check_run_id, is_host_id

    check_run_id(run_id)
    if (agent_id is None) == (ids is None):
        raise typer.BadParameter("give either --id N (one learner) or --ids RANGE (a learner host)", param_hint="--id")
    if agent_id is not None and agent_id < 0:
        raise typer.BadParameter(f"must be non-negative, got {agent_id}", param_hint="--id")
    if ids is not None:
        from fleet.wire.keys import parse_ids

        parse_ids(ids)  # a clear error here rather than in the child
        if host_id is not None and not is_host_id(host_id):
            raise typer.BadParameter(f"must be 1-64 letters, digits, '-' or '_', got {host_id!r}", param_hint="--host-id")
    if not connect and zenoh_config is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    from fleet.wire.transport import check_endpoint

    who = ["fleet.agent.node", "--id", str(agent_id)] if ids is None else ["fleet.host.node", "--ids", ids]
    if host_id is not None and ids is not None:
        who += ["--host-id", host_id]
    if batch not in ("auto", "on", "off"):
        raise typer.BadParameter(f"must be auto, on or off, got {batch!r}", param_hint="--batch")
    if ids is not None:
        who += ["--batch", batch]
    args = [sys.executable, "-m", *who[:1], "--run", run_id, *who[1:],
            "--checkpoint-dir", str(checkpoint_dir), "--connect-timeout", str(connect_timeout)]
    for ep in connect:
        args += ["--connect", check_endpoint(ep)]
    if zenoh_config is not None:
        args += ["--zenoh-config", str(zenoh_config)]
    if no_resume:
        args.append("--no-resume")
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, args)


@app.command()
def monitor(
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint (repeatable)."),
    run_id: str = typer.Option(..., "--run", help="The run's id."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run directory (default runs/<run id>)."),
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="A full Zenoh configuration file."),
    as_json: bool = typer.Option(False, "--json", help="Print the final summary as JSON."),
    dashboard: bool = typer.Option(False, "--dashboard/--no-dashboard", help="Serve the live dashboard."),
    port: int = typer.Option(8080, "--port", help="The dashboard's port."),
    host: str = typer.Option("127.0.0.1", "--host", help="The dashboard's address (0.0.0.0: every interface)."),
) -> None:
    """Run only the monitor: aggregate a fleet's metrics and write its run directory."""
    from fleet.monitor.node import MonitorNode
    from fleet.wire.keys import check_run_id
    from fleet.wire.transport import make_config, open_session

    check_run_id(run_id)
    conf = make_config("client", connect=list(connect), config_file=zenoh_config)
    _log_to_stderr()
    stop = _stop_event()
    with open_session(conf) as session:
        summary = MonitorNode(session, run_id, out or Path("runs") / run_id, stop,
                              dashboard_port=port if dashboard else None, dashboard_host=host).run()
    _emit(summary, as_json)


@app.command()
def status(
    run_id: str = typer.Option(..., "--run", help="The run's id."),
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint (repeatable)."),
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="A full Zenoh configuration file."),
    timeout: float = typer.Option(3.0, "--timeout", help="Seconds to wait for the monitor's answer."),
    as_json: bool = typer.Option(False, "--json", help="Print the status as one JSON object."),
) -> None:
    """Ask a running fleet's monitor for its current figures."""
    from fleet.wire.keys import Keys
    from fleet.wire.transport import make_config, open_session, query_status

    keys = Keys(run_id)
    if not connect and zenoh_config is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    conf = make_config("client", connect=list(connect), config_file=zenoh_config, connect_timeout=timeout)
    with open_session(conf) as session:
        st = query_status(session, keys, timeout=timeout)
    if st is None:
        raise RunError(f"no monitor of run {run_id!r} answered within {timeout:g} s")
    st = {k: v for k, v in st.items() if k not in ("v", "k")}
    if as_json:
        sys.stdout.write(json.dumps(st) + "\n")
    else:
        sys.stdout.write("  ".join(f"{k} {v}" for k, v in st.items()) + "\n")


@app.command()
def experiment(
    which: str = typer.Argument(..., help="border | area | approaches | all"),
    repeats: int = typer.Option(10, "--repeats", help="Runs per condition (seeds 1..R)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Simulated seconds of every run (default: the paper's)."),
    jobs: int = typer.Option(2, "--jobs", help="Worker processes running repeats in parallel."),
    transport: Transport = typer.Option(Transport.inproc, "--transport", help="inproc (fast, same results in lockstep) or zenoh."),
    out: Path = typer.Option(Path("runs/experiments"), "--out", help="Where runs, CSVs, plots and report.md go."),
    quick: bool = typer.Option(False, "--quick", help="Shorten every duration for a smoke run (60/30/30 s)."),
    as_json: bool = typer.Option(False, "--json", help="Print the measured figures as one JSON object."),
    report_only: bool = typer.Option(False, "--report-only", help="Rebuild figures, plots and report.md from the runs already in --out."),
) -> None:
    """Reproduce the paper's experiments with plots and a side-by-side report."""
    from fleet.cli.experiment import EXPERIMENTS, run_experiments
    from fleet.cli.experiment import report_only as rebuild

    if which != "all" and which not in EXPERIMENTS:
        raise typer.BadParameter(f"choose one of {', '.join(EXPERIMENTS)}, all", param_hint="WHICH")
    names = list(EXPERIMENTS) if which == "all" else [which]
    if report_only:
        figures = rebuild(names, out)
    else:
        figures = run_experiments(names, out, repeats=repeats, duration=duration, jobs=jobs,
                                  transport=transport.value, quick=quick)
    if as_json:
        sys.stdout.write(json.dumps(figures) + "\n")
    else:
        sys.stdout.write(f"report: {out / 'report.md'}\n")


@app.command("secure-config")
def secure_config(
    agents: int = typer.Option(..., "--agents", help="Write configurations for agents 0..N-1."),
    run_id: str = typer.Option(..., "--run", help="The run's id (the access-control list names its keys)."),
    out: Path = typer.Option(..., "--out", help="Directory for the files (credentials are mode 0600)."),
    tls: bool = typer.Option(False, "--tls", help="Also make a private CA and a server certificate (openssl) for tls/ endpoints."),
    agents_per_host: int = typer.Option(0, "--agents-per-host", help="Learner hosts of K agents (host-h<first>.json5, as `fleet run --agents-per-process K` names them) instead of one user per agent."),
) -> None:
    """Write Zenoh configurations that let only this fleet in: user/password authentication,
    an access-control list (each agent publishes only on its own keys), optionally TLS."""
    from fleet.cli.secure import write_secure_config

    files = write_secure_config(out, run_id, agents, tls, agents_per_host)
    sys.stderr.write(f"fleet secure-config: wrote {len(files)} files in {out}; world.json5 for `fleet world`, "
                     f"agent-<i>.json5 for `fleet agent --id i`, monitor.json5, operator.json5 for status/command\n")


@app.command()
def bench(
    quick: bool = typer.Option(False, "--quick", help="Shorter runs and fewer sizes (about 2 minutes)."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as one JSON object."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the world-step scaling plot (PNG) here."),
) -> None:
    """Measure speed and memory, side by side in one run, and print the figures."""
    from fleet.cli.bench import run_bench, table

    res = run_bench(quick=quick, plot=plot, say=lambda m: sys.stderr.write(f"bench: {m}\n"))
    sys.stdout.write((json.dumps(res) if as_json else table(res)) + "\n")


_COMMAND_ARGS = {"add_obstacle": ("x", "y", "r?"), "remove_obstacle": ("id|x y",), "resize": ("w", "h"),
                 "pause": (), "resume": (), "stop": ()}


@app.command()
def command(
    cmd: str = typer.Argument(..., help="add_obstacle X Y [R] | remove_obstacle ID | remove_obstacle X Y | "
                                        "resize W H | pause | resume | stop"),
    values: list[float] = typer.Argument(None, help="The command's numbers."),
    run_id: str = typer.Option(..., "--run", help="The run's id."),
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint (repeatable)."),
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="A full Zenoh configuration file."),
    as_json: bool = typer.Option(False, "--json", help="Print the world's reply as JSON."),
) -> None:
    """Change a running world: add or remove an obstacle, resize, pause, resume, stop."""
    from fleet.wire.keys import Keys
    from fleet.wire.transport import make_config, open_session, send_command

    values = values or []
    if cmd not in _COMMAND_ARGS:
        raise typer.BadParameter(f"choose one of {', '.join(_COMMAND_ARGS)}", param_hint="CMD")
    fields: dict = {"cmd": cmd}
    n = len(values)
    if cmd == "add_obstacle" and n in (2, 3):
        fields.update(x=values[0], y=values[1], **({"r": values[2]} if n == 3 else {}))
    elif cmd == "remove_obstacle" and n == 1 and values[0] >= 0 and float(values[0]).is_integer():
        fields["id"] = int(values[0])
    elif cmd == "remove_obstacle" and n == 2:
        fields.update(x=values[0], y=values[1])
    elif cmd == "resize" and n == 2:
        fields.update(w=values[0], h=values[1])
    elif cmd in ("pause", "resume", "stop") and n == 0:
        pass
    else:
        raise typer.BadParameter(f"{cmd} takes {' '.join(_COMMAND_ARGS[cmd]) or 'no values'}, got {n} values",
                                 param_hint="VALUES")
    if not connect and zenoh_config is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    conf = make_config("client", connect=list(connect), config_file=zenoh_config)
    with open_session(conf) as session:
        reply = send_command(session, Keys(run_id), **fields)
    reply = {k: v for k, v in reply.items() if k not in ("v", "k")}
    if as_json:
        sys.stdout.write(json.dumps(reply) + "\n")
    elif reply["ok"]:
        sys.stdout.write(f"{cmd}: done {json.dumps(reply.get('result'))}\n")
    if not reply["ok"]:
        raise FleetError(f"{cmd} refused: {reply.get('error')}")


def _is_usage_error(e: BaseException) -> bool:
    """Typer's (vendored) click UsageError and its subclasses, without a private import."""
    return any(c.__name__ == "UsageError" for c in type(e).__mro__) and hasattr(e, "format_message")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors, exit 2 for bad usage or input, 1 for failures."""
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="fleet")
    except RunError as e:
        sys.stderr.write(f"fleet: run failed: {e}\n")
        sys.exit(1)
    except FleetError as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        sys.exit(2)
    except KeyboardInterrupt:
        sys.stderr.write("fleet: interrupted\n")
        sys.exit(130)
    except Exception as e:
        if type(e).__name__ == "NoArgsIsHelpError":
            sys.exit(0)  # the help text was printed
        if _is_usage_error(e):
            sys.stderr.write(f"fleet: error: {e.format_message()}\n")
            sys.exit(2)
        if type(e).__name__ == "Abort":
            sys.stderr.write("fleet: aborted\n")
            sys.exit(130)
        raise
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
