"""The command line keeps click's and typer's conventions on every command: -h as well as
--help, click's placeholders (INTEGER, PATH, RUN_DIR; never typer's <int>), choices written
[a|b], --version and shell completion on the group (issue: a newcomer's first hour)."""

import re

import pytest
import typer

from fleet import __version__
from fleet.cli.main import app, main  # (importing main registers every command)

COMMANDS = sorted(typer.main.get_command(app).commands)


@pytest.fixture
def run_cli(capsys):
    def call(*args: str) -> tuple[int, str]:
        with pytest.raises(SystemExit) as e:
            main(list(args))
        return e.value.code, capsys.readouterr().out

    return call


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_has_minus_h_and_click_placeholders(name, run_cli):
    (c1, short), (c2, long) = run_cli(name, "-h"), run_cli(name, "--help")
    assert c1 == c2 == 0
    assert short == long and "Usage: fleet " + name in short
    options = short.split("ptions:", 1)[1]  # ("Options:", or the first panel's "World options:")
    assert not re.search(r"--[a-z-]+ <[a-z\[\]]+>", options), (
        f"typer's <type> placeholders in `fleet {name} -h`"
    )
    for line in options.splitlines():  # a choice is [a|b], not "(a|b)" in the help text
        assert not re.search(r"\((?:[a-z-]+\|)+[a-z-]+\)", line), line


def test_the_group_has_version_and_completion(run_cli):
    code, text = run_cli("-h")
    assert code == 0 and "--version" in text and "--install-completion" in text
    assert run_cli("--version") == (0, f"fleet {__version__}\n")


def test_fleet_run_s_help_is_grouped_in_panels_and_every_option_is_in_one(run_cli):
    from fleet.run.options import PANELS, RUN, SPEC

    _, text = run_cli("run", "-h")
    heads = [line[:-1] for line in text.splitlines() if line.endswith("options:")]
    assert heads == [
        "World options",
        "Learner options",
        "Fleet options",
        "Coordination options",
        "Output options",
        "Dashboard options",
        "Other options",
    ]
    missing = [o.name for o in (*SPEC, *RUN) if o.name not in PANELS]
    assert missing == []  # only --help is under "Other options"
    other = text.split("Other options:", 1)[1]
    assert "--help" in other and other.count("--") == 1


def test_choices_are_shown_as_click_shows_them(run_cli):
    _, text = run_cli("run", "-h")
    assert "--approach [angle-distance|cardinal]" in text and "--clock [realtime|lockstep]" in text
    assert "--agents INTEGER" in text and "--qtables PATH" in text
