"""Separate machines, simulated: the world and the monitor in one network namespace, the
agents in another, joined by a veth pair (addresses only inside those namespaces, every
connection made from inside them). Then the link is cut for a few seconds, and the fleet
recovers. Skips where namespaces cannot be made (not root, no `ip`)."""

import json
import subprocess
import sys
import time
import uuid

import pytest

from tests.integration.conftest import in_ns, ip, series_rows, wait_until

pytestmark = pytest.mark.process

CUT_S = 3.0


def test_a_fleet_across_two_hosts_survives_a_cut_link(tmp_path, spawn, two_hosts):
    ns_w, ns_a, dev_a, addr = two_hosts
    run = f"ns{uuid.uuid4().hex[:6]}"
    ep = f"tcp/{addr}:7447"
    out = tmp_path / "run"
    py = sys.executable
    world = spawn(
        in_ns(
            ns_w,
            py,
            "-m",
            "fleet",
            "world",
            "--listen",
            ep,
            "--run",
            run,
            "--agents",
            "3",
            "--out",
            str(out),
            "--obstacles",
            "40",
            "--duration",
            "40",
            "--seed",
            "2",
            "--json",
        )
    )
    spawn(in_ns(ns_w, py, "-m", "fleet.monitor.node", "--connect", ep, "--run", run, "--out", str(out)))
    for i in range(3):
        spawn(
            in_ns(
                ns_a,
                py,
                "-m",
                "fleet.agent.node",
                "--connect",
                ep,
                "--run",
                run,
                "--id",
                str(i),
                "--checkpoint-dir",
                str(tmp_path),
                "--connect-timeout",
                "20",
            )
        )

    def status() -> dict:
        r = subprocess.run(
            in_ns(ns_a, py, "-m", "fleet", "status", "--connect", ep, "--run", run, "--json"),
            capture_output=True,
            text=True,
            timeout=30,
        )
        return json.loads(r.stdout) if r.returncode == 0 else {}

    wait_until(lambda: series_rows(out) >= 5, 60, "five seconds of the fleet across the veth pair")
    before = status()
    assert before["agents_alive"] == 3
    ip("-n", ns_a, "link", "set", dev_a, "down")  # the agents' host drops off the network
    time.sleep(CUT_S)
    ip("-n", ns_a, "link", "set", dev_a, "up")
    wait_until(lambda: status().get("tick", 0) > 0, 30, "status across the restored link")
    cut = status()
    time.sleep(2.0)  # the scans queued during the cut drain, stale answers are dropped
    during = status()
    time.sleep(4.0)
    after = status()
    assert cut["deadline_misses"] > before["deadline_misses"] + 300  # the cut was felt ...
    ticks = after["tick"] - during["tick"]
    new_misses = after["deadline_misses"] - during["deadline_misses"]
    assert after["agents_alive"] == 3 and ticks > 300
    # ... and the fleet recovered: during the cut every decision missed; after it, a few
    # percent at most (0 when the machine is quiet; this VM has noisy neighbours)
    assert new_misses <= 0.1 * 3 * ticks
    out_s, _ = world.communicate(timeout=90)
    assert world.returncode == 0
    assert json.loads(out_s)["t"] == 5000
    print(
        f"cut {CUT_S:g} s: misses before {before['deadline_misses']}, right after {cut['deadline_misses']}, "
        f"then {new_misses} in {ticks} ticks"
    )
