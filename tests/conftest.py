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
