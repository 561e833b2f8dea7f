"""`fleet`: the command line (../shared/interface.md). Each command parses its options, builds
a RunSpec and calls a runner (fleet.run, fleet.lab); bad input exits 2 with one line and no
traceback. The commands live in cli/fleet_commands.py, lab_commands.py and
viewer_commands.py; importing them registers them on the app (cli/app.py)."""

from __future__ import annotations

import sys

import typer

__all__ = [
    "main",
]

try:  # typer vendors click from 0.2x on; before, it used click itself
    from typer._click.exceptions import NoArgsIsHelpError, UsageError
except ImportError:  # pragma: no cover
    from click.exceptions import NoArgsIsHelpError, UsageError

from fleet.cli import fleet_commands, lab_commands, viewer_commands  # noqa: F401 (they register the commands)
from fleet.cli.app import app, conventions
from fleet.wire.errors import FleetError, RunError, Stopped


def main(argv: list[str] | None = None) -> None:
    """Console entry point: one-line errors, exit 2 for bad usage or input, 1 for failures."""
    try:
        cmd = typer.main.get_command(app)
        conventions(cmd)
        rv = cmd.main(args=argv, standalone_mode=False, prog_name="fleet")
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
    if rv == 130:  # (typer's own answer to a KeyboardInterrupt it caught: silent)
        sys.stderr.write("fleet: interrupted\n")
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
