"""Sweeps and experiments beyond one process pool: `fleet sweep` interrupted and resumed, a
Dask LocalCluster against local processes, and a Dask cluster across two network namespaces
(a scheduler and a worker in one, a second worker in the other) that loses a worker mid-sweep.
Every process is real; every test has a hard timeout."""

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.conftest import fleet_cmd, in_ns, wait_until

pytestmark = [pytest.mark.process, pytest.mark.timeout(300)]

pytest.importorskip("distributed")

GRID = "alpha=0.5,1.0 gamma=0.8,0.95"
MEASURED = ("wall_seconds", "rss_world_mb", "rss_agent_max_mb")  # of the machine, not of the run


def results_in(out: Path) -> list[dict]:
    d = out / "results"
    found = []
    for p in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            found.append(json.loads(p.read_text()))
        except ValueError:
            pass  # (written whole or not at all: never torn, but a glob may race a rename)
    return found


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in MEASURED} for r in csv.DictReader(f)]


def procs_naming(text: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text.encode() in (d / "cmdline").read_bytes():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def test_a_sweep_interrupted_and_started_again_runs_only_what_is_missing(tmp_path):
    out = tmp_path / "sweep"
    cmd = fleet_cmd(
        "sweep", "--grid", GRID, "--quick", "--repeats", "3", "--jobs", "2", "--out", str(out), "--json"
    )
    p = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        wait_until(lambda: len(results_in(out)) >= 3 or p.poll() is not None, 120, "three finished runs")
        assert p.poll() is None, f"the sweep ended before it was interrupted: {p.stderr.read()[-500:]}"
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C at a terminal: the whole process group
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err[-800:]
    saved = len(results_in(out))
    assert 3 <= saved < 12 and "finished runs are saved" in err and "Traceback" not in err
    wait_until(lambda: not procs_naming(str(out)), 20, "the sweep's worker processes to be gone")

    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-800:]
    fig = json.loads(r.stdout)
    meta = fig["meta"]
    assert (meta["runs"], meta["resumed"], meta["ran"]) == (12, saved, 12 - saved)
    assert f"{saved} of 12 runs already done (resumed), {12 - saved} to run" in r.stderr
    table = rows(out / "runs.csv")
    assert len(table) == 12 and len({(t["condition"], t["seed"]) for t in table}) == 12
    assert len(results_in(out)) == 12
    assert (out / "heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    assert "![heatmap.png](heatmap.png)" in report and f"**{fig['best']['name']}**" in report
    assert len(fig["conditions"]) == 4 and all(c["runs"] == 3 for c in fig["conditions"])

    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)  # nothing left: nothing runs
    assert again.returncode == 0 and json.loads(again.stdout)["meta"]["ran"] == 0
    assert rows(out / "runs.csv") == table


def test_a_local_dask_cluster_gives_the_runs_of_local_processes(tmp_path):
    args = ("experiment", "border", "--quick", "--repeats", "2", "--duration", "5", "--jobs", "2")
    local = subprocess.run(
        fleet_cmd(*args, "--out", str(tmp_path / "local")), capture_output=True, text=True, timeout=240
    )
    assert local.returncode == 0, local.stderr[-800:]
    dask = subprocess.run(
        fleet_cmd(*args, "--executor", "dask", "--out", str(tmp_path / "dask"), "--json"),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert dask.returncode == 0, dask.stderr[-800:]
    a, b = rows(tmp_path / "local" / "runs.csv"), rows(tmp_path / "dask" / "runs.csv")
    assert len(a) == 8 and all(len(r["digest"]) == 64 for r in a)
    assert a == b  # every figure and every digest
    where = {r["ran_on"] for r in results_in(tmp_path / "dask")}
    assert len(where) == 2 and all(w.startswith("tls://127.0.0.1:") for w in where)  # two workers, over TLS
    assert json.loads(dask.stdout)["meta"]["executor"] == "dask"


def _certificate(d: Path) -> tuple[str, str]:
    """A self-signed certificate and key (the cluster's CA and every member's identity)."""
    cert, key = d / "cert.pem", d / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            str(key),
            "-out",
            str(cert),
            "-days",
            "1",
            "-subj",
            "/CN=fleet-test-cluster",
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return str(cert), str(key)


def test_a_cluster_across_two_hosts_loses_a_worker_mid_sweep_and_runs_everything_once(
    tmp_path, spawn, two_hosts
):
    ns_s, ns_w, _, addr = two_hosts
    if subprocess.run(["which", "openssl"], capture_output=True).returncode != 0:
        pytest.skip("openssl is needed for the cluster's certificate")
    cert, key = _certificate(tmp_path)
    tls = ("--tls-ca-file", cert, "--tls-cert", cert, "--tls-key", key)
    dask = str(Path(sys.executable).parent / "dask")
    sched = f"tls://{addr}:8786"
    scheduler = spawn(
        in_ns(
            ns_s,
            dask,
            "scheduler",
            "--host",
            addr,
            "--port",
            "8786",
            "--protocol",
            "tls",
            "--no-dashboard",
            *tls,
        )
    )
    worker = (
        "worker",
        sched,
        "--nthreads",
        "1",
        "--no-nanny",
        "--no-dashboard",
        "--death-timeout",
        "60",
        *tls,
    )
    spawn(in_ns(ns_s, dask, *worker, "--host", addr, "--name", "here"))
    far_tmp = tmp_path / "far-tmp"  # where the far worker's runs keep their files while they run
    far_tmp.mkdir()
    far = spawn(
        in_ns(ns_w, dask, *worker, "--host", "10.231.0.2", "--name", "there"),
        env={**os.environ, "TMPDIR": str(far_tmp)},
    )
    out = tmp_path / "sweep"
    sweep = spawn(
        in_ns(
            ns_s,
            *fleet_cmd(
                "sweep",
                "--grid",
                GRID,
                "--quick",
                "--repeats",
                "3",
                "--executor",
                "dask",
                "--scheduler",
                sched,
                *tls,
                "--out",
                str(out),
                "--json",
            ),
        )
    )
    far_addr = "tls://10.231.0.2:"

    def far_busy() -> bool:
        return (
            any(r["ran_on"].startswith(far_addr) for r in results_in(out))
            and any(far_tmp.glob("fleet-run-*"))
            or sweep.poll() is not None
        )

    wait_until(far_busy, 150, "the worker in the other namespace to finish a run and start another")
    assert sweep.poll() is None, sweep.stderr.read()[-800:]
    far.kill()  # (ip netns exec execs: this is the worker itself)
    far.wait(10)
    assert list(far_tmp.glob("fleet-run-*")), "the far worker was not killed mid-run"  # a run cut short
    done_before = len(results_in(out))
    stdout, stderr = sweep.communicate(timeout=240)
    assert sweep.returncode == 0, stderr[-800:]
    fig = json.loads(stdout)
    assert done_before < 12 and fig["meta"]["runs"] == 12 and fig["meta"]["ran"] == 12
    table = rows(out / "runs.csv")
    assert len(table) == 12 and len({(t["condition"], t["seed"]) for t in table}) == 12  # each run once
    stored = results_in(out)
    assert len(stored) == 12 and len({r["key"] for r in stored}) == 12
    where = fig["meta"]["where"]
    assert sum(where.values()) == 12 and any(w.startswith(far_addr) for w in where)
    assert any(w.startswith(f"tls://{addr}:") for w in where)  # the rest, and the lost run, ran here
    # the same figures as a sweep on this machine's processes
    local = subprocess.run(
        fleet_cmd(
            "sweep", "--grid", GRID, "--quick", "--repeats", "3", "--out", str(tmp_path / "local"), "--json"
        ),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert local.returncode == 0, local.stderr[-800:]
    assert rows(tmp_path / "local" / "runs.csv") == table
    scheduler.terminate()
    log = scheduler.communicate(timeout=30)[1]
    assert any("Remove worker" in line and "name: there" in line for line in log.splitlines()), log[-2000:]
    assert "lose already computed" not in log  # a result taken is released: never computed twice


def test_a_sweep_that_loses_its_scheduler_stops_in_one_line_and_resumes_on_a_new_one(tmp_path, spawn):
    dask = str(Path(sys.executable).parent / "dask")
    from fleet.wire.transport import free_port

    port = free_port()
    sched = f"tcp://127.0.0.1:{port}"

    def cluster():
        s = spawn([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        w = spawn(
            [
                dask,
                "worker",
                sched,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--death-timeout",
                "30",
            ]
        )
        return s, w

    s, w = cluster()
    out = tmp_path / "sweep"
    cmd = fleet_cmd(
        "sweep",
        "--grid",
        GRID,
        "--quick",
        "--repeats",
        "2",
        "--executor",
        "dask",
        "--scheduler",
        sched,
        "--out",
        str(out),
        "--json",
    )
    p = spawn(cmd)
    wait_until(lambda: len(results_in(out)) >= 1 or p.poll() is not None, 120, "a finished run")
    s.kill()
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1, err[-800:]
    assert f"fleet: run failed: lost the Dask scheduler at {sched}" in err and "Traceback" not in err, err[
        -1500:
    ]
    saved = len(results_in(out))
    assert 1 <= saved < 8
    w.kill()
    w.wait(10)
    s.wait(10)
    cluster()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-800:]
    meta = json.loads(r.stdout)["meta"]
    assert (meta["runs"], meta["resumed"], meta["ran"]) == (8, saved, 8 - saved)
    assert len(rows(out / "runs.csv")) == 8


def test_a_local_dask_cluster_serves_no_dashboard_and_no_http_routes():
    # Dask's scheduler and workers always start an HTTP server (dashboard_address=None is port
    # 8787): fleet's LocalCluster gives them no dashboard and no routes, on free loopback ports
    import re
    import urllib.error
    import urllib.request

    from fleet.lab.executors import DaskExecutor

    ex = DaskExecutor(jobs=1)
    try:
        pids = {
            os.getpid(),
            *(int(p) for p in Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").read_text().split()),
        }
        listening = subprocess.run(
            ["ss", "-ltnpH"], capture_output=True, text=True, timeout=10
        ).stdout.splitlines()
        ports = [
            (line.split()[3], int(m))
            for line in listening
            for m in re.findall(r"pid=(\d+)", line)
            if int(m) in pids
        ]
        assert ports and all(addr.startswith("127.0.0.1:") for addr, _ in ports)
        assert not any(addr.endswith(":8787") for addr, _ in ports)
        answered = []
        for addr, _ in ports:
            try:
                urllib.request.urlopen(f"http://{addr}/status", timeout=3)
                answered.append(addr)  # a page served: a dashboard
            except urllib.error.HTTPError as e:
                assert e.code == 404  # an HTTP server with no routes
            except (OSError, ValueError):
                pass  # not HTTP (Dask's TLS comms)
        assert answered == []
    finally:
        ex.close()
