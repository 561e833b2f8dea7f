"""Helpers for tests with real OS processes over a real local Zenoh session."""

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest


def fleet_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "fleet", *args]


def module_cmd(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def procs_of(run: str) -> list[tuple[int, str]]:
    """Every process on this machine whose command line names ``--run <run>``."""
    found = []
    needle = f"--run\0{run}\0".encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if needle in cmd + b"\0" and int(d.name) != os.getpid():
            found.append((int(d.name), cmd.replace(b"\0", b" ").decode(errors="replace")))
    return found


def agent_pid(run: str, agent_id: int) -> int:
    for pid, cmd in procs_of(run):
        if "fleet.agent.node" in cmd and f"--id {agent_id} " in cmd + " ":
            return pid
    raise AssertionError(f"no process for agent {agent_id} of run {run}")


def series_rows(out: Path) -> int:
    p = out / "series.csv"
    return max(0, len(p.read_text().splitlines()) - 1) if p.exists() else 0


def wait_until(cond, timeout: float, what: str) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


@pytest.fixture
def run_id(request):
    """A fresh run id; any process of the run still alive after the test is killed (and fails it)."""
    rid = f"t{uuid.uuid4().hex[:8]}"
    yield rid
    left = procs_of(rid)
    for pid, _ in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"processes of run {rid} were left running: {left}"


@pytest.fixture
def spawn():
    """Start processes in their own session; kill whatever is left at the end."""
    procs: list[subprocess.Popen] = []

    def start(cmd, **kw):
        p = subprocess.Popen(cmd, stdout=kw.pop("stdout", subprocess.PIPE), stderr=kw.pop("stderr", subprocess.PIPE),
                             text=True, start_new_session=True, **kw)
        procs.append(p)
        return p

    yield start
    for p in procs:  # an orderly stop first (a supervisor then stops its fleet), then a kill
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
