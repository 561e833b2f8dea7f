"""The suite reports as it goes: a failure is named the moment it happens (not only in the
summary at the end), and SIGTERM (a CI runner's timeout, `kill`) interrupts pytest as Ctrl-C
does, so that the summary of what failed so far is still printed."""

import signal
import sys

import pytest


def _interrupt(signum, frame):  # noqa: ARG001
    raise KeyboardInterrupt


def pytest_configure(config):
    if hasattr(signal, "SIGTERM"):
        signal.signal(signal.SIGTERM, _interrupt)


@pytest.hookimpl(trylast=True)
def pytest_runtest_logreport(report):
    if report.failed:
        where = "" if report.when == "call" else f" (in {report.when})"
        sys.stderr.write(f"\nFAILED {report.nodeid}{where}\n")
        sys.stderr.flush()


def pytest_collection_modifyitems(config, items):  # noqa: ARG001
    """The long tests first (``slow``, then ``process``), each group in file order: with
    pytest-xdist's workers (``make test`` runs two) the longest runs start at once and the
    unit tests fill the end, instead of one long run keeping a worker busy after the other
    has finished. A stable sort, the same on every worker (xdist checks they agree)."""
    items.sort(
        key=lambda it: 0 if it.get_closest_marker("slow") else (1 if it.get_closest_marker("process") else 2)
    )
