"""The secure configuration grants exactly what docs/protocol.md's table says: a router with the
world's access-control list, and a session with each user's credentials that tries every key of
the run both ways (publishing, hearing), each in an OS process of its own."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.acl_probe import KEYS
from tests.integration.conftest import fleet_cmd

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[2]


def documented() -> dict[str, dict[str, str]]:
    """The table: user -> key -> its letters ('P', 'H', 'PH' or '')."""
    text = (ROOT / "docs" / "protocol.md").read_text()
    part = text.split("### Who may publish and hear what (the secure configuration)", 1)[1]
    lines = [ln for ln in part.splitlines() if ln.startswith("| `")]
    header = next(ln for ln in part.splitlines() if ln.startswith("| key"))
    users = [c.strip() for c in header.strip("|").split("|")][1:]
    out: dict[str, dict[str, str]] = {u: {} for u in users}
    for ln in lines:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        key = cells[0].strip("`")
        for u, v in zip(users, cells[1:]):
            out[u][key] = "" if v == "-" else v
    return out


def probe(sec: Path, run: str, users: list[str]) -> dict[str, dict[str, str]]:
    from fleet.wire.transport import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    out = sec / "router.json"
    router = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tests.integration.acl_probe",
            "router",
            "--listen",
            ep,
            "--zenoh-config",
            str(sec / "world.json5"),
            "--run",
            run,
            "--out",
            str(out),
            "--seconds",
            str(6 + 4 * len(users)),
        ],
        cwd=ROOT,
    )
    try:
        import time

        time.sleep(1.5)
        heard = {}
        for u in users:
            r = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "tests.integration.acl_probe",
                    "client",
                    "--connect",
                    ep,
                    "--zenoh-config",
                    str(sec / f"{u}.json5"),
                    "--run",
                    run,
                    "--user",
                    u,
                ],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert r.returncode == 0, r.stderr[-2000:]
            heard[u] = set(json.loads(r.stdout.strip().splitlines()[-1])["received"])
        router.wait(60)
    finally:
        if router.poll() is None:
            router.kill()
    published = json.loads(out.read_text())
    return {
        u: {k: ("P" if u in published.get(k, []) else "") + ("H" if k in heard[u] else "") for k in KEYS}
        for u in users
    }


@pytest.mark.parametrize("hosts", [False, True], ids=["agents", "hosts"])
def test_every_user_can_do_exactly_what_the_table_says(tmp_path, hosts):
    run = "acl"
    sec = tmp_path / "sec"
    r = subprocess.run(
        fleet_cmd(
            "secure-config",
            "--agents",
            "2",
            "--run",
            run,
            "--out",
            str(sec),
            *(["--agents-per-host", "2"] if hosts else []),
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    users = ["host-h0" if hosts else "agent-0", "monitor", "operator", "mediator"]
    want = documented()
    assert set(want["agent-0"]) == set(KEYS)  # the table covers every probed key
    got = probe(sec, run, users)
    for u in users:
        mismatch = {k: (got[u][k], want[u][k]) for k in KEYS if got[u][k] != want[u][k]}
        assert mismatch == {}, f"{u}: (observed, documented) {mismatch}"
