"""Helpers for tests with real OS processes over a real local Zenoh session."""

import os
import shutil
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
        p = subprocess.Popen(
            cmd,
            stdout=kw.pop("stdout", subprocess.PIPE),
            stderr=kw.pop("stderr", subprocess.PIPE),
            text=True,
            start_new_session=True,
            **kw,
        )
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


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


@pytest.fixture
def two_hosts():
    """(world namespace, agent namespace, world address); torn down whatever happens."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2's `ip`")
    tag = uuid.uuid4().hex[:6]
    ns_w, ns_a = f"fleet-w-{tag}", f"fleet-a-{tag}"
    try:
        ip("netns", "add", ns_w)
        ip("netns", "add", ns_a)
    except (subprocess.CalledProcessError, OSError) as e:
        for ns in (ns_w, ns_a):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)
        pytest.skip(f"cannot create network namespaces here: {e}")
    try:
        ip("link", "add", f"vw{tag}", "type", "veth", "peer", "name", f"va{tag}")
        ip("link", "set", f"vw{tag}", "netns", ns_w)
        ip("link", "set", f"va{tag}", "netns", ns_a)
        for ns, dev, addr in ((ns_w, f"vw{tag}", "10.231.0.1/24"), (ns_a, f"va{tag}", "10.231.0.2/24")):
            ip("-n", ns, "addr", "add", addr, "dev", dev)
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        yield ns_w, ns_a, f"va{tag}", "10.231.0.1"
    finally:
        for ns in (ns_w, ns_a):
            subprocess.run(["ip", "netns", "pids", ns], capture_output=True, timeout=20)
            pids = subprocess.run(
                ["ip", "netns", "pids", ns], capture_output=True, text=True, timeout=20
            ).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)


def in_ns(ns: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]
