"""The monitor process's options (``fleet.options``): the same for ``python -m
fleet.monitor.node`` and ``fleet monitor``."""

from pathlib import Path

from fleet.options import Option, connect_options, zenoh_config_option

__all__ = [
    "OPTIONS",
]

OPTIONS = (
    connect_options()[0],
    Option("--run", required=True, help="The run's id."),
    Option("--out", Path, help="The run directory (default runs/<run id>)."),
    zenoh_config_option(),
    connect_options()[1],
    Option("--dashboard", bool, negative="--no-dashboard", help="Serve the live dashboard."),
    Option(
        "--port", int, 0, help="The dashboard's port (0: a free one, printed at start), as `fleet run`'s."
    ),
    Option("--host", default="127.0.0.1", help="The dashboard's address (0.0.0.0: every interface)."),
    Option(
        "--dashboard-token",
        help="The dashboard's secret token, needed in its address (?token=...) for "
        "frames and commands (default: $FLEET_DASHBOARD_TOKEN, else a fresh one).",
    ),
    Option(
        "--read-only",
        bool,
        help="The dashboard takes no commands; without a token it shows the fleet to "
        "anyone who reaches it, so it then serves loopback only.",
    ),
    Option("--resume", bool, help="Continue the run directory of a monitor that died (monitor-state.json)."),
    Option(
        "--nice",
        int,
        0,
        help="Lower the CPU priority of the thread that aggregates by N (0-19): on a machine "
        "it shares with the world and learners, they are scheduled first (its Zenoh "
        "threads keep receiving at theirs).",
    ),
    Option(
        "--record",
        bool,
        help="Record the run's messages to <out>/run.mcap, for `fleet replay` and `fleet video` "
        "(a restarted monitor starts run-2.mcap).",
    ),
)
