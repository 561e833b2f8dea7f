"""`fleet`: the command line (../shared/interface.md). It parses options, builds a RunSpec
and calls a runner; bad input exits 2 with one line and no traceback."""

from __future__ import annotations

import inspect
import signal
import sys
import threading
from pathlib import Path
from types import SimpleNamespace
from typing import Optional

import typer

try:  # typer vendors click from 0.2x on; before, it used click itself
    from typer._click.exceptions import NoArgsIsHelpError, UsageError
except ImportError:  # pragma: no cover
    from click.exceptions import NoArgsIsHelpError, UsageError

from fleet.agent.options import OPTIONS as LEARNER
from fleet.monitor.options import OPTIONS as MONITOR
from fleet.options import Option, to_argv
from fleet.run.options import RUN, SPEC, check_choices, check_room, spec_of
from fleet.runtime import json_text
from fleet.wire.errors import FleetError, RunError, Stopped
from fleet.world.options import OPTIONS as WORLD

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="fleet: autonomous agents learning obstacle avoidance with tabular SARSA, "
         "one onboard computer per agent, over Zenoh.",
)


def _typer_param(o: Option) -> inspect.Parameter:
    """A typer parameter for an ``Option`` (the same name, default and help as the node's own)."""
    decl = f"{o.name}/{o.negative}" if o.type is bool and o.negative else o.name
    help = o.help + (f" ({'|'.join(o.choices)})" if o.choices else "")
    if o.repeat:
        ann, default = list[o.type], []
    elif o.type is bool:
        ann, default = bool, o.default
    else:
        ann, default = (o.type if o.default is not None or o.required else Optional[o.type]), o.default
    return inspect.Parameter(o.dest, inspect.Parameter.KEYWORD_ONLY, annotation=ann,
                             default=typer.Option(... if o.required else default, decl, help=help))


def _command(name: str, options: tuple, help: str):
    """Register ``fn(**values)`` as the command ``name`` taking ``options``; values outside an
    option's choices are refused with one line before ``fn`` runs."""
    def register(fn):
        params = [_typer_param(o) for o in options]

        def command(**values):
            check_choices(options, values)
            return fn(**values)

        command.__signature__ = inspect.Signature(params)
        command.__annotations__ = {p.name: p.annotation for p in params}
        command.__doc__ = help
        app.command(name, help=help)(command)
        return fn
    return register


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


def _log_to_stderr() -> None:
    import logging

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")


def _emit(summary: dict, as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json_text(summary) + "\n")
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


@_command("run", (*SPEC, *RUN), "Run a whole fleet on this machine (world + monitor + one learner per agent).")
def run(**v) -> None:
    spec = spec_of(v, v["transport"])
    from fleet.host.batch import use_batch
    use_batch(v["batch"], spec.world.n_agents, spec.learner)  # --batch on where it cannot: one line, now
    check_room(spec.world)  # a density at which free spots cannot exist: one line, now
    if v["agents_per_process"] < 1:
        raise FleetError(f"--agents-per-process must be at least 1, got {v['agents_per_process']}")
    if v["negotiate"] and v["agents_per_process"] > 1 and spec.transport == "zenoh":
        raise FleetError("--negotiate runs with one agent per process: not with --agents-per-process")
    if spec.world.n_agents < 1:
        raise FleetError(f"--agents must be at least 1 for a run (a `fleet world` may start empty), got {spec.world.n_agents}")
    _seconds("--agent-timeout", v["agent_timeout"])
    if not (0 <= v["port"] <= 65535):
        raise FleetError(f"--port must be in 0-65535, got {v['port']}")
    if v["listen"] is not None:
        from fleet.wire.transport import check_endpoint
        check_endpoint(v["listen"])
    if spec.transport == "zenoh":
        if v["dashboard"]:
            from fleet.wire.transport import check_port_free
            check_port_free(v["port"])
        if v["dashboard_token"] is not None and len(v["dashboard_token"]) < 16:
            raise FleetError("--dashboard-token must be at least 16 characters")
        _check_machine(spec.world.n_agents, v["agents_per_process"])
    if not 0 <= v["monitor_nice"] <= 19:
        raise FleetError(f"--monitor-nice must be in 0-19, got {v['monitor_nice']}")
    if v["monitor_nice"] and spec.transport == "inproc":
        raise FleetError("--monitor-nice needs --transport zenoh (in process there is no monitor process)")
    if v["zenoh_config"] is not None:
        if spec.transport == "inproc":
            raise FleetError("--zenoh-config needs --transport zenoh")
        from fleet.wire.transport import make_config
        make_config("router", config_file=str(v["zenoh_config"]))  # a missing or invalid file: one line, now
    spec.check_out_free()
    if spec.qtables_in is not None:  # a corrupt initial table: one line, before anything starts
        from fleet.agent.learner import check_initial_tables
        check_initial_tables(spec.qtables_in, spec.learner, range(spec.world.n_agents), spec.world.sensor_range)
    if v["record"]:
        from fleet.monitor.recording import check_available
        check_available()  # without the extra: one line, before anything starts
    stop = _stop_event()
    if spec.transport == "inproc":
        from fleet.run.inproc import run_inproc
        summary = run_inproc(spec, stop, progress=v["progress"], record=v["record"], batch=v["batch"])
    else:
        from fleet.run.supervisor import run_fleet
        summary = run_fleet(spec, listen=v["listen"], stop=stop, progress=v["progress"],
                            dashboard_port=v["port"] if v["dashboard"] else None, restart=v["restart"],
                            dashboard_token=v["dashboard_token"], read_only=v["read_only"],
                            agent_timeout=v["agent_timeout"], agents_per_process=v["agents_per_process"],
                            zenoh_config=str(v["zenoh_config"]) if v["zenoh_config"] is not None else None,
                            record=v["record"], batch=v["batch"], monitor_nice=v["monitor_nice"])
    _emit(summary, v["as_json"])


_JSON = Option("--json", bool, dest="as_json", help="Print the final figures as one JSON object on stdout.")

#: Peak resident memory of one agent process, and of one learner in a learner host (MiB; measured,
#: docs/performance.md), for checking a fleet against the machine before it starts.
AGENT_PROCESS_MIB, HOSTED_LEARNER_MIB, MAX_PROCESSES = 30.0, 0.15, 2000


def _seconds(name: str, v: float, most: float = 3600.0) -> None:
    """A timeout: a finite number of seconds, positive, at most ``most``."""
    import math

    if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= most):
        raise FleetError(f"{name} must be a number of seconds in (0, {most:g}], got {v}")


def _check_machine(n_agents: int, per_process: int) -> None:
    """Refuse a Zenoh fleet this machine cannot hold: too many processes, or more memory than
    it has free (one line that says what would fit)."""
    procs = -(-n_agents // max(1, per_process))
    need = procs * AGENT_PROCESS_MIB + n_agents * (HOSTED_LEARNER_MIB if per_process > 1 else 0.0) + 200
    try:
        with open("/proc/meminfo") as f:
            free = next(int(line.split()[1]) for line in f if line.startswith("MemAvailable:")) / 1024
    except (OSError, StopIteration, ValueError):
        free = None
    if procs > MAX_PROCESSES or (free is not None and need > 0.9 * free):
        per = max(1, -(-n_agents // MAX_PROCESSES))
        room = "" if free is None else f" ({need / 1024:.1f} GiB of the {free / 1024:.1f} GiB free)"
        raise FleetError(f"{n_agents} agents in {procs} processes is more than this machine holds{room}: "
                         f"use --agents-per-process {max(per, 100)} (learner hosts) or fewer --agents")


@_command("world", (*SPEC, *WORLD, _JSON), "Run only the world process (router), for fleets spread over several machines.")
def world(**v) -> None:
    from fleet.world.node import serve

    spec = spec_of(v)
    _seconds("--agent-timeout", v["agent_timeout"])
    _seconds("--join-timeout", v["join_timeout"], 86_400.0)
    from fleet.wire.transport import check_endpoint, check_listen_free
    from fleet.world.options import admission
    check_listen_free(check_endpoint(v["listen"]))
    admission(spec.world.n_agents, v["admit_ids"])  # a bad --admit-ids: one line, now
    check_room(spec.world)
    from fleet.wire.spec import check_writable_dir
    check_writable_dir(spec.out_dir, "output directory")
    _log_to_stderr()
    sys.stderr.write(f"fleet world: run {spec.run}, listening on {v['listen']}, expecting {spec.world.n_agents} agents\n")
    done = serve(spec, SimpleNamespace(**v), _stop_event())
    if v["as_json"]:
        sys.stdout.write(json_text({"run": spec.run, **done}) + "\n")
    else:
        sys.stdout.write(f"world {spec.run}: {done['t']} ticks, {done['reason']}, deadline misses {done['late']}\n")


@_command("agent", LEARNER, "Run one learner (an onboard computer), or with --ids a learner host, that joins a "
                            "world. The learner runs in a fresh, lean process (no numpy, no typer): this command "
                            "replaces itself with `python -m fleet.agent.node` (`fleet.host.node` for --ids).")
def agent(**v) -> None:
    import os

    from fleet.wire.keys import check_run_id, is_host_id, parse_ids
    from fleet.wire.transport import check_endpoint

    check_run_id(v["run"])
    if (v["id"] is None) == (v["ids"] is None):
        raise typer.BadParameter("give either --id N (one learner) or --ids RANGE (a learner host)", param_hint="--id")
    if v["id"] is not None and v["id"] < 0:
        raise typer.BadParameter(f"must be non-negative, got {v['id']}", param_hint="--id")
    if v["ids"] is not None:
        parse_ids(v["ids"])  # a clear error here rather than in the child
        if v["host_id"] is not None and not is_host_id(v["host_id"]):
            raise typer.BadParameter(f"must be 1-64 letters, digits, '-' or '_', got {v['host_id']!r}",
                                     param_hint="--host-id")
    if not v["connect"] and v["zenoh_config"] is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    for ep in v["connect"]:
        check_endpoint(ep)
    module = "fleet.agent.node" if v["ids"] is None else "fleet.host.node"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, [sys.executable, "-m", module, *to_argv(LEARNER, **v)])


@_command("monitor", (*MONITOR, _JSON), "Run only the monitor: aggregate a fleet's metrics and write its run directory.")
def monitor(**v) -> None:
    from fleet.monitor.node import run as run_monitor
    from fleet.wire.keys import check_run_id

    check_run_id(v["run"])
    _log_to_stderr()
    _emit(run_monitor(SimpleNamespace(**v), _stop_event()), v["as_json"])


from fleet.mediator.options import OPTIONS as MEDIATOR  # noqa: E402


@_command("mediator", MEDIATOR, "Run a mediator: watch a fleet's snapshots from above and tell the agents of a jam "
                                "which one goes and which wait (agents started with --mediator listen).")
def mediator(**v) -> None:
    from fleet.mediator.node import main as mediator_main

    rc = mediator_main(to_argv(MEDIATOR, **v))
    if rc:
        raise typer.Exit(rc)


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
    _seconds("--timeout", timeout)
    if not connect and zenoh_config is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    conf = make_config("client", connect=list(connect), config_file=zenoh_config, connect_timeout=timeout)
    with open_session(conf) as session:
        st = query_status(session, keys, timeout=timeout)
    if st is None:
        raise RunError(f"no monitor of run {run_id!r} answered within {timeout:g} s")
    st = {k: v for k, v in st.items() if k not in ("v", "k")}
    if as_json:
        sys.stdout.write(json_text(st) + "\n")
    else:
        sys.stdout.write("  ".join(f"{k} {v}" for k, v in st.items()) + "\n")


@app.command()
def experiment(
    which: str = typer.Argument(..., help="border | area | approaches | sensitivity | all (the paper's) | congestion "
                                          "(beyond the paper: section 5.1)"),
    repeats: int = typer.Option(10, "--repeats", help="Runs per condition (seeds 1..R)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Simulated seconds of every run (default: the paper's)."),
    jobs: int = typer.Option(2, "--jobs", help="Worker processes running repeats in parallel."),
    transport: str = typer.Option("inproc", "--transport", help="inproc (fast, same results in lockstep) or zenoh."),
    out: Path = typer.Option(Path("runs/experiments"), "--out", help="Where runs, CSVs, plots and report.md go."),
    quick: bool = typer.Option(False, "--quick", help="Shorten every duration for a smoke run (60/30/30 s)."),
    as_json: bool = typer.Option(False, "--json", help="Print the measured figures as one JSON object."),
    report_only: bool = typer.Option(False, "--report-only", help="Rebuild figures, plots and report.md from the runs already in --out."),
    record: bool = typer.Option(False, "--record", help="Record every run (runs/<experiment>/<condition>/seed-N/run.mcap), "
                                                        "to watch one with fleet replay or fleet video."),
    executor: str = typer.Option("local", "--executor", help="Where the runs execute: local (--jobs processes) or "
                                                           "dask (a Dask cluster; the cluster extra)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="The Dask scheduler, tcp://HOST:8786 or "
                                                                      "tls://... (default: a LocalCluster of --jobs workers)."),
    tls_ca_file: Optional[Path] = typer.Option(None, "--tls-ca-file", help="A tls:// scheduler's CA certificate."),
    tls_cert: Optional[Path] = typer.Option(None, "--tls-cert", help="This client's certificate for a tls:// scheduler."),
    tls_key: Optional[Path] = typer.Option(None, "--tls-key", help="This client's private key for a tls:// scheduler."),
    resume: bool = typer.Option(False, "--resume", help="Keep the runs an interrupted experiment in --out finished; "
                                                        "run only the others."),
) -> None:
    """Reproduce the paper's experiments with plots and a side-by-side report."""
    from fleet.lab.experiment import BEYOND, EXPERIMENTS, run_experiments
    from fleet.lab.experiment import report_only as rebuild

    if which != "all" and which not in EXPERIMENTS + BEYOND:
        raise typer.BadParameter(f"choose one of {', '.join(EXPERIMENTS + BEYOND)}, all", param_hint="WHICH")
    names = list(EXPERIMENTS) if which == "all" else [which]
    if report_only:
        figures = rebuild(names, out)
    else:
        if record:
            from fleet.monitor.recording import check_available
            check_available()
        from fleet.lab.executors import make_executor
        ex = make_executor(executor, jobs, scheduler, {"tls_ca_file": tls_ca_file, "tls_cert": tls_cert,
                                                       "tls_key": tls_key})
        _interruptible()
        try:
            figures = run_experiments(names, out, repeats=repeats, duration=duration, jobs=jobs,
                                      transport=transport, quick=quick, record=record, executor=ex, resume=resume)
        except KeyboardInterrupt:
            _saved_note(out / "results")
            raise
        finally:
            ex.close()
    if as_json:
        sys.stdout.write(json_text(figures) + "\n")
    else:
        sys.stdout.write(f"report: {out / 'report.md'}\n")


def _interruptible() -> None:
    """Ctrl-C (and SIGTERM) interrupt this command, even when it was started with SIGINT ignored
    (a background job of a shell, a CI runner): what is done is saved, the rest stops."""
    def interrupt(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)


def _saved_note(results: Path) -> None:
    n = len(list(results.glob("*.json"))) if results.is_dir() else 0
    sys.stderr.write(f"fleet: {n} finished runs are saved in {results}; the same command again runs only the others\n")


def _sweep_options() -> tuple:
    from fleet.lab.sweep import METRICS, NOT_SWEPT

    base = tuple(o for o in SPEC if o.dest not in NOT_SWEPT or o.dest == "seed")
    base = tuple(Option("--duration", float, help="Simulated seconds of every run (default 300; --quick 30).")
                 if o.dest == "duration" else
                 Option("--seed", int, 0, help="Seeds S+1..S+R for the R repeats (the same for every condition).")
                 if o.dest == "seed" else o for o in base)
    return (
        Option("--grid", required=True,
               help="The grid: 'name=v1,v2 name=v1,...' over `fleet run` options (alpha=0.5,1.0 gamma=0.8,0.95), "
                    "or a .toml/.json file of name = [values]."),
        Option("--repeats", int, help="Runs per condition (default 5; --quick 2)."),
        Option("--jobs", int, 2, help="Local worker processes, or the LocalCluster's workers with --executor dask."),
        Option("--executor", default="local", choices=("local", "dask"),
               help="Where the runs execute: local processes, or a Dask cluster (the cluster extra)."),
        Option("--scheduler", help="The Dask scheduler, tcp://HOST:8786 or tls://... (default: a LocalCluster)."),
        Option("--tls-ca-file", Path, help="A tls:// scheduler's CA certificate."),
        Option("--tls-cert", Path, help="This client's certificate for a tls:// scheduler."),
        Option("--tls-key", Path, help="This client's private key for a tls:// scheduler."),
        Option("--out", Path, Path("runs/sweep"), help="Where runs, results/, runs.csv, sweep.json, plots and "
                                                       "report.md go."),
        Option("--quick", bool, help="A smoke sweep: 30 s runs, 2 repeats (unless given)."),
        Option("--metric", default="collisions_per_distance", choices=METRICS,
               help="What the best setting minimises."),
        Option("--heatmap", help="The two parameters of the heatmap, X,Y (default: the first two that vary)."),
        Option("--fresh", bool, help="Run everything again (default: keep the runs --out already has)."),
        Option("--transport", default="inproc", choices=("inproc", "zenoh"),
               help="inproc (fast; the same figures in lockstep) or zenoh (every run a fleet of processes)."),
        Option("--json", bool, dest="as_json", help="Print the sweep's figures as one JSON object on stdout."),
        *base,
    )


@_command("sweep", _sweep_options(), "Sweep a grid of `fleet run` options, repeated, on local processes or a "
                                     "Dask cluster; resumable; a report with a heatmap and the best setting.")
def sweep(**v) -> None:
    import shlex

    from fleet.lab.executors import make_executor
    from fleet.lab.sweep import DURATION, QUICK_DURATION, load_grid, parse_grid, run_sweep

    text = v["grid"]
    grid = load_grid(Path(text)) if text.lower().endswith((".toml", ".json")) else parse_grid(text)
    repeats = v["repeats"] if v["repeats"] is not None else (2 if v["quick"] else 5)
    duration = v["duration"] if v["duration"] is not None else (QUICK_DURATION if v["quick"] else DURATION)
    heatmap = None
    if v["heatmap"]:
        parts = [p.strip() for p in v["heatmap"].split(",")]
        if len(parts) != 2 or not all(parts):
            raise FleetError(f"--heatmap must be X,Y (two parameters of the grid), got {v['heatmap']!r}")
        heatmap = (parts[0].lstrip("-"), parts[1].lstrip("-"))
    from fleet.lab.sweep import sweep_work
    work = sweep_work(grid, v, repeats, duration, v["out"], v["transport"])  # every bad value: one line, before a cluster
    ex = make_executor(v["executor"], v["jobs"], v["scheduler"],
                       {"tls_ca_file": v["tls_ca_file"], "tls_cert": v["tls_cert"], "tls_key": v["tls_key"]})
    _interruptible()
    try:
        fig = run_sweep(grid, v, v["out"], repeats=repeats, duration=duration, executor=ex, jobs=v["jobs"],
                        metric=v["metric"], heatmap=heatmap, fresh=v["fresh"], transport=v["transport"],
                        command="fleet " + shlex.join(sys.argv[1:]), work=work)
    except KeyboardInterrupt:
        _saved_note(v["out"] / "results")
        raise
    finally:
        ex.close()
    if v["as_json"]:
        sys.stdout.write(json_text(fig) + "\n")
    else:
        b = fig.get("best", {})
        sys.stdout.write(f"best: {b.get('name')}  report: {v['out'] / 'report.md'}\n")


@app.command()
def replay(
    run_dir: Path = typer.Argument(..., help="A run directory with a recording (run.mcap), or the .mcap file."),
    port: int = typer.Option(0, "--port", help="The dashboard's port (0: a free one, printed at start)."),
    host: str = typer.Option("127.0.0.1", "--host", help="The dashboard's address."),
    dashboard_token: Optional[str] = typer.Option(None, "--dashboard-token",
                                                  help="The dashboard's secret (default: a fresh one, in its address)."),
    read_only: bool = typer.Option(False, "--read-only", help="Frames only: nobody can play, pause or seek."),
) -> None:
    """Watch a recorded run again in the dashboard: play, pause, 0.25x-16x, step, seek; its
    charts, agents and Q-tables as of any moment. Ctrl-C stops."""
    if not (0 <= port <= 65535):
        raise FleetError(f"--port must be in 0-65535, got {port}")
    if dashboard_token is not None and len(dashboard_token) < 16:
        raise FleetError("--dashboard-token must be at least 16 characters")
    from fleet.monitor.recording import check_available
    from fleet.run.replay import serve_replay

    check_available()
    serve_replay(run_dir, _stop_event(), port, host, dashboard_token, read_only)


@app.command()
def video(
    run_dir: Path = typer.Argument(..., help="A run directory with a recording (run.mcap), or the .mcap file."),
    out: Path = typer.Option(..., "--out", help="The video file to write (.mp4, H.264)."),
    fps: float = typer.Option(25.0, "--fps", help="Frames per simulated second."),
    start: Optional[float] = typer.Option(None, "--from", help="First simulated second (default: the recording's start)."),
    end: Optional[float] = typer.Option(None, "--to", help="Last simulated second (default: the recording's end)."),
    scale: float = typer.Option(1.0, "--scale", help="Pixels per world pixel."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress on stderr."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as one JSON object."),
) -> None:
    """Draw a recorded run's world view to a video file, headless (numpy and the ffmpeg of the
    video extra)."""
    from fleet.monitor.recording import check_available
    from fleet.run.replay import make_video

    check_available()
    r = make_video(run_dir, out, fps, start, end, scale, progress)
    if as_json:
        sys.stdout.write(json_text(r) + "\n")
    else:
        sys.stdout.write(f"video: {r['frames']} frames ({r['to'] - r['from']:g} s at {r['fps']:g} fps) in {r['path']}\n")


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
    from fleet.run.secure import write_secure_config

    files = write_secure_config(out, run_id, agents, tls, agents_per_host)
    sys.stderr.write(f"fleet secure-config: wrote {len(files)} files in {out}; world.json5 for `fleet world`, "
                     f"agent-<i>.json5 for `fleet agent --id i`, monitor.json5, operator.json5 for status/command\n")


@app.command()
def bench(
    quick: bool = typer.Option(False, "--quick", help="Shorter runs and fewer sizes (about 2 minutes)."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as one JSON object."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the world-step scaling plot (PNG) here."),
    baseline: Optional[str] = typer.Option(
        None, "--baseline", metavar="PYTHON",
        help="Another fleet's Python (e.g. an earlier commit's .venv/bin/python): first run this build beside it, "
             "in interleaved pairs of the same runs."),
) -> None:
    """Measure speed and memory, side by side in one run, and print the figures."""
    from fleet.lab.bench import BenchError, baseline_of, run_bench, table

    if baseline is not None:
        try:
            baseline_of(baseline)  # one line now, not after minutes of figures
        except BenchError as e:
            raise typer.BadParameter(str(e).split(": ", 1)[1], param_hint="--baseline") from None
    res = run_bench(quick=quick, plot=plot, say=lambda m: sys.stderr.write(f"bench: {m}\n"), baseline=baseline)
    sys.stdout.write((json_text(res) if as_json else table(res)) + "\n")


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
    import math

    from fleet.wire.keys import Keys
    from fleet.wire.transport import make_config, open_session, send_command

    values = values or []
    if not all(math.isfinite(x) and abs(x) <= 1e9 for x in values):
        raise typer.BadParameter(f"values must be finite numbers of at most 1e9 in size, got {values}",
                                 param_hint="VALUES")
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
        sys.stdout.write(json_text(reply) + "\n")
    elif reply["ok"]:
        sys.stdout.write(f"{cmd}: done {json_text(reply.get('result'))}\n")
    if not reply["ok"]:
        raise FleetError(f"{cmd} refused: {reply.get('error')}")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors, exit 2 for bad usage or input, 1 for failures."""
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="fleet")
    except RunError as e:
        sys.stderr.write(f"fleet: run failed: {e}\n")
        sys.exit(1)
    except Stopped:
        sys.stderr.write("fleet: interrupted\n")
        sys.exit(130)
    except FleetError as e:
        sys.stderr.write(f"fleet: error: {e}\n")
        sys.exit(2)
    except (KeyboardInterrupt, typer.Abort):
        sys.stderr.write("fleet: interrupted\n")
        sys.exit(130)
    except NoArgsIsHelpError as e:
        sys.stdout.write(e.format_message() + "\n")  # `fleet` alone: the help
        sys.exit(0)
    except UsageError as e:
        sys.stderr.write(f"fleet: error: {' '.join(e.format_message().split())}\n")
        sys.exit(2)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
