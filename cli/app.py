"""The typer app and what every command shares: options turned into typer parameters (one
definition per option, fleet.options), stop signals, one-line errors, the summary printed."""

from __future__ import annotations

import inspect
import signal
import sys
import threading
import types
from pathlib import Path
from typing import Optional

import typer

from fleet.options import Option
from fleet.run.options import PANELS, apply_config_file, check_choices
from fleet.runtime import interrupt_if_stuck, json_text, stuck_after
from fleet.wire.errors import FleetError

__all__ = [
    "AGENT_PROCESS_MIB",
    "HOSTED_LEARNER_MIB",
    "JSON",
    "MAX_PROCESSES",
    "METAVARS",
    "app",
    "check_machine",
    "check_seconds",
    "conventions",
    "interruptible",
    "log_to_stderr",
    "options_command",
    "print_summary",
    "saved_note",
    "stop_event",
]

app = typer.Typer(
    add_completion=True,  # typer's own: fleet --install-completion / --show-completion
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="fleet: autonomous agents learning obstacle avoidance with tabular SARSA, "
    "one onboard computer per agent, over Zenoh.",
)


def _typer_param(o: Option) -> inspect.Parameter:
    """A typer parameter for an ``Option`` (the same name, default and help as the node's own)."""
    decl = f"{o.name}/{o.negative}" if o.type is bool and o.negative else o.name
    help = o.help
    metavar = f"[{'|'.join(o.choices)}]" if o.choices else None
    if o.repeat:
        ann, default = list[o.type], []
    elif o.type is bool:
        ann, default = bool, o.default
    else:
        ann, default = (o.type if o.default is not None or o.required else Optional[o.type]), o.default
    return inspect.Parameter(
        o.dest,
        inspect.Parameter.KEYWORD_ONLY,
        annotation=ann,
        default=typer.Option(
            ... if o.required else default,
            decl,
            help=help,
            metavar=metavar,
            rich_help_panel=PANELS.get(o.name),
        ),
    )


def options_command(name: str, options: tuple, help: str):
    """Register ``fn(**values)`` as the command ``name`` taking ``options``; values outside an
    option's choices are refused with one line before ``fn`` runs."""

    def register(fn):
        params = [_typer_param(o) for o in options]
        params.append(
            inspect.Parameter("typer_ctx", inspect.Parameter.KEYWORD_ONLY, annotation=typer.Context)
        )

        def command(typer_ctx: typer.Context, **values):
            check_choices(options, values)
            if values.get("config") is not None:  # (a TOML file of the same options; the command line wins)
                given = {
                    k
                    for k in values
                    if getattr(typer_ctx.get_parameter_source(k), "name", "") == "COMMANDLINE"
                }
                values = apply_config_file(options, values, Path(values["config"]), given)
            return fn(**values)

        command.__signature__ = inspect.Signature(params)
        command.__annotations__ = {p.name: p.annotation for p in params}
        command.__doc__ = help
        app.command(name, help=help)(command)
        return fn

    return register


#: click's placeholders for a value of each type (typer's own are <int>, <str>, ...).
METAVARS = {"int": "INTEGER", "float": "FLOAT", "str": "TEXT", "Path": "PATH"}


def _options_in_panels(self, ctx, formatter) -> None:
    """click's options section, one section per panel (PANELS), in the order they first come,
    the options of no panel (--help among them) last, under "Other options"."""
    groups: dict[str, list] = {}
    for p in self.get_params(ctx):
        row = p.get_help_record(ctx)
        if row is not None:
            groups.setdefault(getattr(p, "rich_help_panel", None) or "", []).append(row)
    for title, rows in sorted(groups.items(), key=lambda kv: kv[0] == ""):
        with formatter.section((title or "Other") + " options" if len(groups) > 1 else "Options"):
            formatter.write_dl(rows)


def conventions(group) -> None:
    """Every command's placeholders as click writes them (INTEGER, PATH, an argument's name in
    capitals such as RUN_DIR), choices written [a|b], and its options grouped in panels."""
    for cmd in group.commands.values():
        cmd.format_options = types.MethodType(_options_in_panels, cmd)
        for p in cmd.params:
            if p.metavar is not None:
                continue
            if p.param_type_name == "argument":
                p.metavar = p.name.upper()
                continue
            kind = p.bare_type()
            kind = kind[5:-1] if kind.startswith("list[") else kind
            if kind in METAVARS:
                p.metavar = METAVARS[kind]


def stop_event() -> threading.Event:
    """SIGINT and SIGTERM set an event; the runners finish the tick and shut down."""
    stop = threading.Event()

    def handler(signum, frame):  # noqa: ARG001
        if stop.is_set():  # a second Ctrl-C: give up at once
            raise KeyboardInterrupt
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    interrupt_if_stuck(stop, stuck_after())  # (a plug-in stuck in its step: the second signal, sent for us)
    return stop


def log_to_stderr() -> None:
    """The process's log (INFO and above, each line stamped with its time and logger) on stderr:
    for the commands that run one process of a fleet in the foreground (world, monitor)."""
    import logging  # lazy: the command loads its room when it runs

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(message)s")


def print_summary(summary: dict, as_json: bool) -> None:
    """A run's summary on stdout: one JSON object with ``as_json`` (--json), else a few lines of
    its figures (the run, its ticks and times, collisions, memory, digest, where its files are)."""
    if as_json:
        sys.stdout.write(json_text(summary) + "\n")
        sys.stdout.flush()
        return
    rss = summary.get("rss_mb", {})
    learner = summary.get("learner", "sarsa")
    design = {"sarsa": summary["approach"], "reactive": "reactive"}.get(
        learner, f"{learner} {summary['approach']}"
    )
    lines = [
        f"run {summary['run']}  {design}  {summary['agents']} agents  "
        f"{summary['obstacles']} obstacles  {summary.get('transport', '')} {summary.get('clock', '')}",
    ]
    bags = summary.get("bags")
    if bags:  # a scenario's run leads with what it is for: the bags
        p95 = bags.get("delivery_s", {}).get("p95")
        lines.append(
            f"  bags delivered {bags['delivered']} of {bags['bags']}  ({bags['per_hour']:g} an hour)  "
            f"waiting {bags['waiting']}  delivery p95 {'n/a' if p95 is None else f'{p95:g} s'}"
        )
    lines += [
        f"  {summary['ticks']} ticks = {summary['sim_seconds']:g} s simulated in "
        f"{summary['wall_seconds']:g} s wall",
        f"  collisions {summary['collisions']}  (events {summary['collision_events']})  "
        f"leaves {summary['leaves']}  distance {summary['distance']:.0f} px",
        f"  collisions per distance {summary['collisions_per_distance']:.4f}  "
        f"deadline misses {summary['deadline_misses']}",
        f"  contacts {summary.get('contacts', 0)}  stuck {summary.get('stuck_seconds', 0):g} cart-s  "
        f"deadlocks {summary.get('deadlocks', 0)} ({summary.get('deadlocked_seconds', 0):g} cart-s)",
        f"  processes {summary['processes']}  peak RSS MiB: world {rss.get('world')}  "
        f"monitor {rss.get('monitor')}  agent max {rss.get('agent_max')}",
        f"  digest {summary['digest']}",
        f"  files in {summary.get('out')}",
    ]
    sys.stdout.write("\n".join(lines) + "\n")


#: ``--json``: the final figures as one JSON object on stdout (``print_summary``'s ``as_json``).
JSON = Option("--json", bool, dest="as_json", help="Print the final figures as one JSON object on stdout.")

#: Peak resident memory of one agent process, and of one learner in a learner host (MiB; measured,
#: docs/performance.md), for checking a fleet against the machine before it starts.
AGENT_PROCESS_MIB, HOSTED_LEARNER_MIB, MAX_PROCESSES = 30.0, 0.15, 2000


def check_seconds(name: str, v: float, most: float = 3600.0) -> None:
    """A timeout: a finite number of seconds, positive, at most ``most``."""
    import math  # lazy: the command loads its room when it runs

    if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= most):
        raise FleetError(f"{name} must be a number of seconds in (0, {most:g}], got {v}")


def check_machine(n_agents: int, per_process: int) -> None:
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
        raise FleetError(
            f"{n_agents} agents in {procs} processes is more than this machine holds{room}: "
            f"use --agents-per-process {max(per, 100)} (learner hosts) or fewer --agents"
        )


def interruptible() -> None:
    """Ctrl-C (and SIGTERM) interrupt this command, even when it was started with SIGINT ignored
    (a background job of a shell, a CI runner): what is done is saved, the rest stops."""

    def interrupt(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)


def saved_note(results: Path) -> None:
    """On stderr: how many finished runs an interrupted experiment or sweep saved in ``results``,
    and that the same command again runs only the others."""
    n = len(list(results.glob("*.json"))) if results.is_dir() else 0
    sys.stderr.write(
        f"fleet: {n} finished runs are saved in {results}; the same command again runs only the others\n"
    )


def _version(value: bool) -> None:
    if value:
        from fleet import __version__  # lazy: the command loads its room when it runs

        sys.stdout.write(f"fleet {__version__}\n")
        raise typer.Exit()


@app.callback()
def _group(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print fleet's version and exit."
    ),
) -> None:
    """fleet: autonomous agents learning obstacle avoidance with tabular SARSA."""
