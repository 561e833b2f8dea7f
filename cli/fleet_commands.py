"""The fleet's commands: run, world, agent, monitor, mediator, status, command."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Optional

import typer

from fleet.agent.options import OPTIONS as LEARNER
from fleet.cli.app import (
    JSON,
    app,
    check_machine,
    check_seconds,
    log_to_stderr,
    options_command,
    print_summary,
    stop_event,
)
from fleet.monitor.options import OPTIONS as MONITOR
from fleet.options import ZENOH_CONFIG, to_argv
from fleet.run.options import RUN, SPEC, check_room, spec_of
from fleet.runtime import json_text
from fleet.wire.errors import FleetError, RunError
from fleet.world.options import OPTIONS as WORLD

__all__ = ["agent", "command", "mediator", "monitor", "run", "status", "world"]


@options_command(
    "run", (*SPEC, *RUN), "Run a whole fleet on this machine (world + monitor + one learner per agent)."
)
def run(**v) -> None:
    spec = spec_of(v, v["transport"])
    from fleet.host.batch import use_batch  # lazy: the command loads its room when it runs

    use_batch(v["batch"], spec.world.n_agents, spec.learner)  # --batch on where it cannot: one line, now
    check_room(spec.world)  # a density at which free spots cannot exist: one line, now
    if v["agents_per_process"] < 1:
        raise FleetError(f"--agents-per-process must be at least 1, got {v['agents_per_process']}")
    if v["negotiate"] and v["agents_per_process"] > 1 and spec.transport == "zenoh":
        raise FleetError("--negotiate runs with one agent per process: not with --agents-per-process")
    if v["mediation"] == "steer" and v["agents_per_process"] > 1 and spec.transport == "zenoh":
        raise FleetError("--mediation steer runs with one agent per process: not with --agents-per-process")
    if spec.world.n_agents < 1:
        raise FleetError(
            "--agents must be at least 1 for a run (a `fleet world` may start empty), got "
            f"{spec.world.n_agents}"
        )
    check_seconds("--agent-timeout", v["agent_timeout"])
    if not (0 <= v["port"] <= 65535):
        raise FleetError(f"--port must be in 0-65535, got {v['port']}")
    if v["listen"] is not None:
        from fleet.wire import transport  # lazy: the command loads its room when it runs

        transport.check_listen_free(
            transport.check_endpoint(v["listen"])
        )  # (before the run's directory is made)
    if spec.transport == "zenoh":
        if v["dashboard"]:
            from fleet.wire.transport import check_port_free  # lazy: the command loads its room when it runs

            check_port_free(v["port"])
        if v["dashboard_token"] is not None and len(v["dashboard_token"]) < 16:
            raise FleetError("--dashboard-token must be at least 16 characters")
        check_machine(spec.world.n_agents, v["agents_per_process"])
    if not 0 <= v["monitor_nice"] <= 19:
        raise FleetError(f"--monitor-nice must be in 0-19, got {v['monitor_nice']}")
    if v["monitor_nice"] and spec.transport == "inproc":
        raise FleetError("--monitor-nice needs --transport zenoh (in process there is no monitor process)")
    if v["zenoh_config"] is not None:
        if spec.transport == "inproc":
            raise FleetError("--zenoh-config needs --transport zenoh")
        from fleet.wire.transport import make_config  # lazy: the command loads its room when it runs

        make_config("router", config_file=str(v["zenoh_config"]))  # a missing or invalid file: one line, now
    spec.check_out_free()
    if spec.qtables_in is not None:  # a corrupt initial table: one line, before anything starts
        from fleet.agent.learner import check_initial_tables  # lazy: the command loads its room when it runs

        check_initial_tables(
            spec.qtables_in, spec.learner, range(spec.world.n_agents), spec.world.sensor_range
        )
    if v["record"]:
        from fleet.recording import check_available  # lazy: the command loads its room when it runs

        check_available()  # without the extra: one line, before anything starts
    stop = stop_event()
    if spec.transport == "inproc":
        from fleet.run.inproc import run_inproc  # lazy: the command loads its room when it runs

        summary = run_inproc(spec, stop, progress=v["progress"], record=v["record"], batch=v["batch"])
    else:
        from fleet.run.supervisor import run_fleet  # lazy: the command loads its room when it runs

        summary = run_fleet(
            spec,
            listen=v["listen"],
            stop=stop,
            progress=v["progress"],
            dashboard_port=v["port"] if v["dashboard"] else None,
            restart=v["restart"],
            dashboard_token=v["dashboard_token"],
            read_only=v["read_only"],
            agent_timeout=v["agent_timeout"],
            agents_per_process=v["agents_per_process"],
            zenoh_config=str(v["zenoh_config"]) if v["zenoh_config"] is not None else None,
            record=v["record"],
            batch=v["batch"],
            monitor_nice=v["monitor_nice"],
        )
    print_summary(summary, v["as_json"])


@options_command(
    "world",
    (*SPEC, *WORLD, JSON),
    "Run only the world process (router), for fleets spread over several machines.",
)
def world(**v) -> None:
    from fleet.world.node import serve  # lazy: the command loads its room when it runs

    spec = spec_of(v)
    check_seconds("--agent-timeout", v["agent_timeout"])
    check_seconds("--join-timeout", v["join_timeout"], 86_400.0)
    from fleet.wire.transport import (
        check_endpoint,
        check_listen_free,
    )  # lazy: the command loads its room when it runs
    from fleet.world.options import admission  # lazy: the command loads its room when it runs

    check_listen_free(check_endpoint(v["listen"]))
    admission(spec.world.n_agents, v["admit_ids"])  # a bad --admit-ids: one line, now
    check_room(spec.world)
    from fleet.wire.spec import check_writable_dir  # lazy: the command loads its room when it runs

    check_writable_dir(spec.out_dir, "output directory")
    log_to_stderr()
    sys.stderr.write(
        f"fleet world: run {spec.run}, listening on {v['listen']}, expecting {spec.world.n_agents} agents\n"
    )
    done = serve(spec, SimpleNamespace(**v), stop_event())
    if v["as_json"]:
        sys.stdout.write(json_text({"run": spec.run, **done}) + "\n")
    else:
        sys.stdout.write(
            f"world {spec.run}: {done['t']} ticks, {done['reason']}, deadline misses {done['late']}\n"
        )


@options_command(
    "agent",
    LEARNER,
    "Run one learner (an onboard computer), or with --ids a learner host, that joins a "
    "world. The learner runs in a fresh, lean process (no numpy, no typer): this command "
    "replaces itself with `python -m fleet.agent.node` (`fleet.host.node` for --ids).",
)
def agent(**v) -> None:
    import os  # lazy: the command loads its room when it runs

    from fleet.wire.keys import (
        check_run_id,
        is_host_id,
        parse_ids,
    )  # lazy: the command loads its room when it runs
    from fleet.wire.transport import check_endpoint  # lazy: the command loads its room when it runs

    check_run_id(v["run"])
    if (v["id"] is None) == (v["ids"] is None):
        raise typer.BadParameter(
            "give either --id N (one learner) or --ids RANGE (a learner host)", param_hint="--id"
        )
    if v["id"] is not None and v["id"] < 0:
        raise typer.BadParameter(f"must be non-negative, got {v['id']}", param_hint="--id")
    if v["ids"] is not None:
        parse_ids(v["ids"])  # a clear error here rather than in the child
        if v["host_id"] is not None and not is_host_id(v["host_id"]):
            raise typer.BadParameter(
                f"must be 1-64 letters, digits, '-' or '_', got {v['host_id']!r}", param_hint="--host-id"
            )
    if not v["connect"] and v["zenoh_config"] is None:
        raise typer.BadParameter("give --connect ENDPOINT or --zenoh-config FILE", param_hint="--connect")
    for ep in v["connect"]:
        check_endpoint(ep)
    module = "fleet.agent.node" if v["ids"] is None else "fleet.host.node"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, [sys.executable, "-m", module, *to_argv(LEARNER, **v)])


@options_command(
    "monitor",
    (*MONITOR, JSON),
    "Run only the monitor: aggregate a fleet's metrics and write its run directory.",
)
def monitor(**v) -> None:
    from fleet.monitor.node import run as run_monitor  # lazy: the command loads its room when it runs
    from fleet.wire.keys import check_run_id  # lazy: the command loads its room when it runs

    check_run_id(v["run"])
    log_to_stderr()
    print_summary(run_monitor(SimpleNamespace(**v), stop_event()), v["as_json"])


from fleet.mediator.options import OPTIONS as MEDIATOR  # noqa: E402


@options_command(
    "mediator",
    MEDIATOR,
    "Run a mediator: watch a fleet's snapshots from above and tell the agents of a jam "
    "which one goes and which wait (agents started with --mediator listen).",
)
def mediator(**v) -> None:
    from fleet.mediator.node import main as mediator_main  # lazy: the command loads its room when it runs
    from fleet.mediator.options import check  # lazy: the command loads its room when it runs

    check(
        v["radius"], v["min_size"], v["stuck_px"], v["hold"]
    )  # (here: `fleet: error:` and exit 2, one line)
    rc = mediator_main(to_argv(MEDIATOR, **v))
    if rc:
        raise typer.Exit(rc)


@app.command()
def status(
    run_id: str = typer.Option(..., "--run", help="The run's id."),
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint (repeatable)."),
    zenoh_config: Optional[Path] = typer.Option(None, ZENOH_CONFIG[0], help=ZENOH_CONFIG[1]),
    timeout: float = typer.Option(3.0, "--timeout", help="Seconds to wait for the monitor's answer."),
    as_json: bool = typer.Option(False, "--json", help="Print the status as one JSON object."),
) -> None:
    """Ask a running fleet's monitor for its current figures."""
    from fleet.wire.keys import Keys  # lazy: the command loads its room when it runs
    from fleet.wire.transport import (  # lazy: the command loads its room when it runs
        make_config,
        open_session,
        query_status,
    )

    keys = Keys(run_id)
    check_seconds("--timeout", timeout)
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


_COMMAND_ARGS = {
    "add_obstacle": ("x", "y", "r?"),
    "remove_obstacle": ("id|x y",),
    "resize": ("w", "h"),
    "pause": (),
    "resume": (),
    "stop": (),
}


@app.command()
def command(
    cmd: str = typer.Argument(
        ...,
        help="add_obstacle X Y [R] | remove_obstacle ID | remove_obstacle X Y | "
        "resize W H | pause | resume | stop",
    ),
    values: list[float] = typer.Argument(None, help="The command's numbers."),
    run_id: str = typer.Option(..., "--run", help="The run's id."),
    connect: list[str] = typer.Option([], "--connect", help="The world's endpoint (repeatable)."),
    zenoh_config: Optional[Path] = typer.Option(None, ZENOH_CONFIG[0], help=ZENOH_CONFIG[1]),
    as_json: bool = typer.Option(False, "--json", help="Print the world's reply as JSON."),
) -> None:
    """Change a running world: add or remove an obstacle, resize, pause, resume, stop."""
    import math  # lazy: the command loads its room when it runs

    from fleet.wire.keys import Keys  # lazy: the command loads its room when it runs
    from fleet.wire.transport import (  # lazy: the command loads its room when it runs
        make_config,
        open_session,
        send_command,
    )

    values = values or []
    if not all(math.isfinite(x) and abs(x) <= 1e9 for x in values):
        raise typer.BadParameter(
            f"values must be finite numbers of at most 1e9 in size, got {values}", param_hint="VALUES"
        )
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
        raise typer.BadParameter(
            f"{cmd} takes {' '.join(_COMMAND_ARGS[cmd]) or 'no values'}, got {n} values", param_hint="VALUES"
        )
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
