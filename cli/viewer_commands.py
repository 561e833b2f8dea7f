"""The viewers' and tools' commands: replay, video, secure-config."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from fleet.cli.app import (
    app,
    stop_event,
)
from fleet.runtime import json_text
from fleet.wire.errors import FleetError

__all__ = ["replay", "secure_config", "video"]


@app.command()
def replay(
    run_dir: Path = typer.Argument(
        ..., help="A run directory with a recording (run.mcap), or the .mcap file."
    ),
    port: int = typer.Option(0, "--port", help="The dashboard's port (0: a free one, printed at start)."),
    host: str = typer.Option("127.0.0.1", "--host", help="The dashboard's address."),
    dashboard_token: Optional[str] = typer.Option(
        None, "--dashboard-token", help="The dashboard's secret (default: a fresh one, in its address)."
    ),
    read_only: bool = typer.Option(False, "--read-only", help="Frames only: nobody can play, pause or seek."),
) -> None:
    """Watch a recorded run again in the dashboard: play, pause, 0.25x-16x, step, seek; its
    charts, agents and Q-tables as of any moment. Ctrl-C stops."""
    if not (0 <= port <= 65535):
        raise FleetError(f"--port must be in 0-65535, got {port}")
    if dashboard_token is not None and len(dashboard_token) < 16:
        raise FleetError("--dashboard-token must be at least 16 characters")
    from fleet.recording import check_available  # lazy: the command loads its room when it runs
    from fleet.run.replay import serve_replay  # lazy: the command loads its room when it runs

    check_available()
    serve_replay(run_dir, stop_event(), port, host, dashboard_token, read_only)


@app.command()
def video(
    run_dir: Path = typer.Argument(
        ..., help="A run directory with a recording (run.mcap), or the .mcap file."
    ),
    out: Path = typer.Option(..., "--out", help="The video file to write (.mp4, H.264)."),
    fps: float = typer.Option(25.0, "--fps", help="Frames per simulated second."),
    start: Optional[float] = typer.Option(
        None, "--from", help="First simulated second (default: the recording's start)."
    ),
    end: Optional[float] = typer.Option(
        None, "--to", help="Last simulated second (default: the recording's end)."
    ),
    scale: float = typer.Option(1.0, "--scale", help="Pixels per world pixel."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress on stderr."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as one JSON object."),
    heatmap: bool = typer.Option(
        False, "--heatmap", help="Tint where carts collided (red) and waited (blue) so far."
    ),
) -> None:
    """Draw a recorded run's world view to a video file, headless (numpy and the ffmpeg of the
    video extra); a scenario's stations and bags delivered too."""
    from fleet.recording import check_available  # lazy: the command loads its room when it runs
    from fleet.run.replay import make_video  # lazy: the command loads its room when it runs

    check_available()
    r = make_video(run_dir, out, fps, start, end, scale, progress, heatmap)
    if as_json:
        sys.stdout.write(json_text(r) + "\n")
    else:
        sys.stdout.write(
            f"video: {r['frames']} frames ({r['to'] - r['from']:g} s at {r['fps']:g} fps) in {r['path']}\n"
        )


@app.command("secure-config")
def secure_config(
    agents: int = typer.Option(..., "--agents", help="Write configurations for agents 0..N-1."),
    run_id: str = typer.Option(..., "--run", help="The run's id (the access-control list names its keys)."),
    out: Path = typer.Option(..., "--out", help="Directory for the files (credentials are mode 0600)."),
    tls: bool = typer.Option(
        False, "--tls", help="Also make a private CA and a server certificate (openssl) for tls/ endpoints."
    ),
    agents_per_host: int = typer.Option(
        0,
        "--agents-per-host",
        help="Learner hosts of K agents (host-h<first>.json5, as `fleet run --agents-per-process K` names "
        "them) instead of one user per agent.",
    ),
) -> None:
    """Write Zenoh configurations that let only this fleet in: user/password authentication,
    an access-control list (each agent publishes only on its own keys), optionally TLS."""
    from fleet.run.secure import write_secure_config  # lazy: the command loads its room when it runs

    files = write_secure_config(out, run_id, agents, tls, agents_per_host)
    sys.stderr.write(
        f"fleet secure-config: wrote {len(files)} files in {out}; world.json5 for `fleet world`, "
        f"agent-<i>.json5 for `fleet agent --id i`, monitor.json5, operator.json5 for status/command\n"
    )
