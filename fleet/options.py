"""Command-line options defined once, for both surfaces a process has.

Every process module can run on its own (``python -m fleet.agent.node ...``: what ``fleet run``
spawns, what an onboard computer runs) and through the ``fleet`` command (typer). Both parse
the same table of ``Option``s: the node's entry point builds an argparse parser from it (the
lean agent must not import typer), ``fleet.cli.main`` builds the typer command from it, and the
supervisor builds a child's argv from it (``to_argv``), so an option has one name, one default
and one help text everywhere. Stdlib only.
"""

from __future__ import annotations

import argparse

__all__ = [
    "CONNECT",
    "CONNECT_TIMEOUT",
    "Option",
    "ZENOH_CONFIG",
    "connect_options",
    "parser",
    "to_argv",
    "zenoh_config_option",
]


class Option:
    """One option: ``--name`` (and for a switch, its ``negative`` such as ``--no-name``)."""

    __slots__ = ("name", "dest", "type", "default", "help", "repeat", "negative", "required", "choices")

    def __init__(
        self,
        name: str,
        type: type = str,
        default=None,
        help: str = "",
        repeat: bool = False,
        negative: str | None = None,
        required: bool = False,
        choices: tuple | None = None,
        dest: str | None = None,
    ) -> None:
        self.name, self.type, self.default, self.help = name, type, default, help
        self.repeat, self.negative, self.required, self.choices = repeat, negative, required, choices
        self.dest = dest or name.lstrip("-").replace("-", "_")
        if repeat and default is None:
            self.default = []
        if type is bool and default is None:
            self.default = False

    def __repr__(self) -> str:
        return f"Option({self.name!r})"


#: Options every process takes alike (one name, one help text).
ZENOH_CONFIG = (
    "--zenoh-config",
    "A Zenoh configuration file to start from (transport settings, TLS, "
    "authentication); fleet sets the mode and the endpoints.",
)
CONNECT = ("--connect", "The world's endpoint, e.g. tcp/HOST:7447 (repeatable).")
CONNECT_TIMEOUT = ("--connect-timeout", 10.0, "Seconds to reach the world at start.")


def zenoh_config_option() -> Option:
    from pathlib import Path  # lazy: kept off the lean agent process

    return Option(ZENOH_CONFIG[0], Path, help=ZENOH_CONFIG[1])


def connect_options() -> tuple[Option, Option]:
    """--connect and --connect-timeout, as every client process takes them."""
    return (
        Option(CONNECT[0], repeat=True, help=CONNECT[1]),
        Option(CONNECT_TIMEOUT[0], float, CONNECT_TIMEOUT[1], help=CONNECT_TIMEOUT[2]),
    )


def parser(prog: str, description: str, options: tuple[Option, ...]) -> argparse.ArgumentParser:
    """An argparse parser for ``options`` (a node's own entry point)."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    for o in options:
        if o.type is bool:
            p.add_argument(o.name, dest=o.dest, action="store_true", default=o.default, help=o.help)
            if o.negative:
                p.add_argument(o.negative, dest=o.dest, action="store_false", help=argparse.SUPPRESS)
        elif o.repeat:
            p.add_argument(o.name, dest=o.dest, action="append", type=o.type, default=[], help=o.help)
        else:
            p.add_argument(
                o.name,
                dest=o.dest,
                type=o.type,
                default=o.default,
                required=o.required,
                choices=o.choices,
                help=o.help,
            )
    return p


def to_argv(options: tuple[Option, ...], **values) -> list[str]:
    """The argv that gives ``values`` (by dest) to a process parsing ``options``; a value that
    is not an option of the table is a mistake, raised at once (KeyError)."""
    by_dest = {o.dest: o for o in options}
    argv: list[str] = []
    for dest, v in values.items():
        o = by_dest[dest]
        if v is None:
            continue
        if o.type is bool:
            if v:
                argv.append(o.name)
            elif o.negative:
                argv.append(o.negative)
        elif o.repeat:
            for x in v:
                argv += [o.name, str(x)]
        else:
            argv += [o.name, str(v)]
    return argv
