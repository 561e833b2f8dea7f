"""The lab's commands: experiment, sweep, bench."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from fleet.cli.app import (
    app,
    interruptible,
    options_command,
    saved_note,
)
from fleet.options import Option
from fleet.run.options import SPEC
from fleet.runtime import json_text
from fleet.wire.errors import FleetError

__all__ = ["bench", "experiment", "sweep"]


@app.command()
def experiment(
    which: str = typer.Argument(
        ...,
        metavar="border|area|approaches|sensitivity|all|congestion|throughput",
        help="An experiment of the paper's (all: the four), or congestion or throughput "
        "(beyond the paper: section 5.1, and carts carrying bags).",
    ),
    repeats: int = typer.Option(10, "--repeats", help="Runs per condition (seeds 1..R)."),
    duration: Optional[float] = typer.Option(
        None, "--duration", help="Simulated seconds of every run (default: the paper's)."
    ),
    jobs: int = typer.Option(2, "--jobs", help="Worker processes running repeats in parallel."),
    transport: str = typer.Option(
        "inproc", "--transport", help="inproc (fast, same results in lockstep) or zenoh."
    ),
    out: Path = typer.Option(
        Path("runs/experiments"), "--out", help="Where runs, CSVs, plots and report.md go."
    ),
    quick: bool = typer.Option(False, "--quick", help="Shorten every duration for a smoke run (60/30/30 s)."),
    as_json: bool = typer.Option(False, "--json", help="Print the measured figures as one JSON object."),
    report_only: bool = typer.Option(
        False, "--report-only", help="Rebuild figures, plots and report.md from the runs already in --out."
    ),
    record: bool = typer.Option(
        False,
        "--record",
        help="Record every run (runs/<experiment>/<condition>/seed-N/run.mcap), "
        "to watch one with fleet replay or fleet video.",
    ),
    executor: str = typer.Option(
        "local",
        "--executor",
        help="Where the runs execute: local (--jobs processes) or dask (a Dask cluster; the cluster extra).",
    ),
    scheduler: Optional[str] = typer.Option(
        None,
        "--scheduler",
        help="The Dask scheduler, tcp://HOST:8786 or tls://... (default: a LocalCluster of --jobs workers).",
    ),
    tls_ca_file: Optional[Path] = typer.Option(
        None, "--tls-ca-file", help="A tls:// scheduler's CA certificate."
    ),
    tls_cert: Optional[Path] = typer.Option(
        None, "--tls-cert", help="This client's certificate for a tls:// scheduler."
    ),
    tls_key: Optional[Path] = typer.Option(
        None, "--tls-key", help="This client's private key for a tls:// scheduler."
    ),
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Keep the runs an interrupted experiment in --out finished; run only the others.",
    ),
    scenario: Optional[list[str]] = typer.Option(
        None,
        "--scenario",
        help="throughput: a scenario (a shipped name or "
        "a TOML file; repeatable; default: open, hall and pier).",
    ),
    counts: Optional[str] = typer.Option(
        None,
        "--counts",
        help="throughput: the fleet sizes, e.g. 2,4,8,16 (default "
        "2,4,8,16,24,32,48,64; --quick 2,4,8 and at most 3 seeds).",
    ),
    designs: Optional[str] = typer.Option(
        None,
        "--designs",
        help="throughput: the carrier designs, e.g. reactive,cardinal (default: every one of "
        "lab/conditions.py's CARRIERS).",
    ),
    warmup: Optional[float] = typer.Option(
        None,
        "--warmup",
        help="throughput: simulated seconds of the learners' "
        "training run (seed 1001) whose tables each measured run starts from "
        "(default: the runs' duration; 0: empty tables).",
    ),
) -> None:
    """Reproduce the paper's experiments with plots and a side-by-side report."""
    from fleet.lab.conditions import BEYOND, EXPERIMENTS  # lazy: the command loads its room when it runs
    from fleet.lab.experiment import report_only as rebuild  # lazy: the command loads its room when it runs
    from fleet.lab.experiment import run_experiments  # lazy: the command loads its room when it runs

    if which != "all" and which not in EXPERIMENTS + BEYOND:
        raise typer.BadParameter(f"choose one of {', '.join(EXPERIMENTS + BEYOND)}, all", param_hint="WHICH")
    names = list(EXPERIMENTS) if which == "all" else [which]
    if (scenario or counts or designs or warmup is not None) and which != "throughput":
        raise FleetError("--scenario, --counts, --designs and --warmup are the throughput experiment's")
    if warmup is not None and not (warmup >= 0 and warmup < 1e7):
        raise FleetError(f"--warmup must be 0 or more simulated seconds, got {warmup:g}")
    if which == "throughput" and report_only:
        raise FleetError(
            "--report-only: give --resume instead for throughput (its finished runs are kept, the "
            "figures, plots and report rebuilt from them)"
        )
    if report_only:
        figures = rebuild(names, out)
    else:
        if record:
            from fleet.recording import check_available  # lazy: the command loads its room when it runs

            check_available()
        from fleet.lab.executors import make_executor  # lazy: the command loads its room when it runs

        ex = make_executor(
            executor, jobs, scheduler, {"tls_ca_file": tls_ca_file, "tls_cert": tls_cert, "tls_key": tls_key}
        )
        interruptible()
        try:
            if which == "throughput":
                from fleet.lab.conditions import SCENARIOS  # lazy: the command loads its room when it runs
                from fleet.lab.throughput import (
                    run_throughput,
                )  # lazy: the command loads its room when it runs

                figures = run_throughput(
                    out,
                    tuple(scenario or SCENARIOS),
                    _counts(counts),
                    repeats,
                    duration,
                    jobs,
                    quick,
                    ex,
                    resume,
                    warmup,
                    _designs(designs),
                )
            else:
                figures = run_experiments(
                    names,
                    out,
                    repeats=repeats,
                    duration=duration,
                    jobs=jobs,
                    transport=transport,
                    quick=quick,
                    record=record,
                    executor=ex,
                    resume=resume,
                )
        except KeyboardInterrupt:
            saved_note(out / "results")
            raise
        finally:
            ex.close()
    if as_json:
        sys.stdout.write(json_text(figures) + "\n")
    else:
        sys.stdout.write(f"report: {out / 'report.md'}\n")


def _designs(text: str | None) -> tuple | None:
    """--designs reactive,cardinal as names (the lab checks them against its CARRIERS)."""
    if text is None:
        return None
    return tuple(x.strip() for x in text.split(","))


def _counts(text: str | None) -> tuple | None:
    """--counts 2,4,8 as integers (the lab checks that they are positive and ascending)."""
    if text is None:
        return None
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise FleetError(f"--counts must look like 2,4,8,16, got {text!r}") from None


def _sweep_options() -> tuple:
    from fleet.lab.sweep import METRICS, NOT_SWEPT  # lazy: the command loads its room when it runs

    base = tuple(o for o in SPEC if o.dest not in NOT_SWEPT or o.dest == "seed")
    base = tuple(
        Option("--duration", float, help="Simulated seconds of every run (default 300; --quick 30).")
        if o.dest == "duration"
        else Option("--seed", int, 0, help="Seeds S+1..S+R for the R repeats (the same for every condition).")
        if o.dest == "seed"
        else o
        for o in base
    )
    return (
        Option(
            "--grid",
            required=True,
            help="The grid: 'name=v1,v2 name=v1,...' over `fleet run` options (alpha=0.5,1.0 "
            "gamma=0.8,0.95), "
            "or a .toml/.json file of name = [values].",
        ),
        Option("--repeats", int, help="Runs per condition (default 5; --quick 2)."),
        Option(
            "--jobs",
            int,
            2,
            help="Local worker processes, or the LocalCluster's workers with --executor dask.",
        ),
        Option(
            "--executor",
            default="local",
            choices=("local", "dask"),
            help="Where the runs execute: local processes, or a Dask cluster (the cluster extra).",
        ),
        Option(
            "--scheduler", help="The Dask scheduler, tcp://HOST:8786 or tls://... (default: a LocalCluster)."
        ),
        Option("--tls-ca-file", Path, help="A tls:// scheduler's CA certificate."),
        Option("--tls-cert", Path, help="This client's certificate for a tls:// scheduler."),
        Option("--tls-key", Path, help="This client's private key for a tls:// scheduler."),
        Option(
            "--out",
            Path,
            Path("runs/sweep"),
            help="Where runs, results/, runs.csv, sweep.json, plots and report.md go.",
        ),
        Option("--quick", bool, help="A smoke sweep: 30 s runs, 2 repeats (unless given)."),
        Option(
            "--metric",
            default="collisions_per_distance",
            choices=METRICS,
            help="What the best setting minimises.",
        ),
        Option(
            "--heatmap", help="The two parameters of the heatmap, X,Y (default: the first two that vary)."
        ),
        Option("--fresh", bool, help="Run everything again (default: keep the runs --out already has)."),
        Option(
            "--transport",
            default="inproc",
            choices=("inproc", "zenoh"),
            help="inproc (fast; the same figures in lockstep) or zenoh (every run a fleet of processes).",
        ),
        Option(
            "--json", bool, dest="as_json", help="Print the sweep's figures as one JSON object on stdout."
        ),
        *base,
    )


@options_command(
    "sweep",
    _sweep_options(),
    "Sweep a grid of `fleet run` options, repeated, on local processes or a "
    "Dask cluster; resumable; a report with a heatmap and the best setting. "
    "Every run is in lockstep (so no --clock): its figures are then the same on "
    "any machine, however loaded.",
)
def sweep(**v) -> None:
    import shlex  # lazy: the command loads its room when it runs

    from fleet.lab.executors import make_executor  # lazy: the command loads its room when it runs
    from fleet.lab.sweep import (  # lazy: the command loads its room when it runs
        DURATION,
        QUICK_DURATION,
        load_grid,
        parse_grid,
        run_sweep,
    )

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
    from fleet.lab.sweep import sweep_work  # lazy: the command loads its room when it runs

    work = sweep_work(
        grid, v, repeats, duration, v["out"], v["transport"]
    )  # every bad value: one line, before a cluster
    ex = make_executor(
        v["executor"],
        v["jobs"],
        v["scheduler"],
        {"tls_ca_file": v["tls_ca_file"], "tls_cert": v["tls_cert"], "tls_key": v["tls_key"]},
    )
    interruptible()
    try:
        fig = run_sweep(
            grid,
            v,
            v["out"],
            repeats=repeats,
            duration=duration,
            executor=ex,
            jobs=v["jobs"],
            metric=v["metric"],
            heatmap=heatmap,
            fresh=v["fresh"],
            transport=v["transport"],
            command="fleet " + shlex.join(sys.argv[1:]),
            work=work,
        )
    except KeyboardInterrupt:
        saved_note(v["out"] / "results")
        raise
    finally:
        ex.close()
    if v["as_json"]:
        sys.stdout.write(json_text(fig) + "\n")
    else:
        b = fig.get("best", {})
        sys.stdout.write(f"best: {b.get('name')}  report: {v['out'] / 'report.md'}\n")


@app.command()
def bench(
    quick: bool = typer.Option(False, "--quick", help="Shorter runs and fewer sizes (about 2 minutes)."),
    as_json: bool = typer.Option(False, "--json", help="Print the figures as one JSON object."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the world-step scaling plot (PNG) here."),
    baseline: Optional[str] = typer.Option(
        None,
        "--baseline",
        metavar="PYTHON",
        help="Another fleet's Python (e.g. an earlier commit's .venv/bin/python): first run this "
        "build beside it, "
        "in interleaved pairs of the same runs.",
    ),
    smoke: bool = typer.Option(
        False,
        "--smoke",
        hidden=True,
        help="The quick bench's every figure on tiny sizes, in seconds (the suite's check of the bench's "
        "machinery: its figures measure nothing).",
    ),
) -> None:
    """Measure speed and memory, side by side in one run, and print the figures."""
    from fleet.lab.bench import (  # lazy: the command loads its room when it runs
        SMOKE,
        BenchError,
        baseline_of,
        run_bench,
        table,
    )

    if baseline is not None:
        try:
            baseline_of(baseline)  # one line now, not after minutes of figures
        except BenchError as e:
            raise typer.BadParameter(str(e).split(": ", 1)[1], param_hint="--baseline") from None
    res = run_bench(
        quick=quick,
        plot=plot,
        say=lambda m: sys.stderr.write(f"bench: {m}\n"),
        baseline=baseline,
        plan=SMOKE if smoke else None,
    )
    sys.stdout.write((json_text(res) if as_json else table(res)) + "\n")
