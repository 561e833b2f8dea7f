"""The security recipe: `fleet secure-config` output keeps uninvited sessions out and agents
within their own keys (user/password authentication and an access-control list, Zenoh's own),
with real processes on loopback."""

import json
import signal
import subprocess

import pytest

from tests.integration.conftest import fleet_cmd, module_cmd, wait_until

pytestmark = pytest.mark.process


def status(ep, run, cfg):
    r = subprocess.run(
        fleet_cmd("status", "--connect", ep, "--run", run, "--json", "--zenoh-config", str(cfg)),
        capture_output=True,
        text=True,
        timeout=30,
    )
    return json.loads(r.stdout) if r.returncode == 0 else None


def intrude(ep, run, *args):
    r = subprocess.run(
        module_cmd("tests.integration.intruder", "--connect", ep, "--run", run, *args),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


@pytest.mark.parametrize(
    "tls,hosts", [(False, False), (True, False), (False, True)], ids=["tcp", "tls", "host"]
)
def test_only_the_fleet_gets_in_and_agents_keep_to_their_keys(tmp_path, spawn, tls, hosts):
    from fleet.wire.spec import RunSpec
    from fleet.wire.transport import free_port
    from fleet.wire.world_config import WorldConfig

    run = "secured"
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
            *(["--tls"] if tls else []),
            *(["--agents-per-host", "2"] if hosts else []),
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert (sec / "credentials.txt").stat().st_mode & 0o077 == 0
    assert sec.stat().st_mode & 0o777 == 0o700  # the directory holds the CA's key too
    assert all(f.stat().st_mode & 0o077 == 0 for f in sec.glob("*.json5"))
    if tls:
        assert (sec / "ca.key").stat().st_mode & 0o077 == 0
    proto = "tls" if tls else "tcp"
    ep = f"{proto}/127.0.0.1:{free_port()}" if not tls else f"tls/localhost:{free_port()}"
    out = tmp_path / "run"
    spec = RunSpec(
        world=WorldConfig(n_agents=2, n_obstacles=20, seed=1),
        duration=60.0,
        clock="realtime",
        transport="zenoh",
        run=run,
        out=out,
    )
    out.mkdir()
    (out / "config.json").write_text(json.dumps(spec.to_dict()))
    world = spawn(
        module_cmd(
            "fleet.world.node",
            "--spec",
            str(out / "config.json"),
            "--listen",
            ep,
            "--zenoh-config",
            str(sec / "world.json5"),
        )
    )
    spawn(
        module_cmd(
            "fleet.monitor.node",
            "--connect",
            ep,
            "--run",
            run,
            "--out",
            str(out),
            "--zenoh-config",
            str(sec / "monitor.json5"),
        )
    )
    if hosts:  # one learner host carries both agents, with the host's user
        spawn(
            module_cmd(
                "fleet.host.node",
                "--connect",
                ep,
                "--run",
                run,
                "--ids",
                "0-1",
                "--host-id",
                "h0",
                "--checkpoint-dir",
                str(out),
                "--zenoh-config",
                str(sec / "host-h0.json5"),
            )
        )
    else:
        for i in range(2):
            spawn(
                module_cmd(
                    "fleet.agent.node",
                    "--connect",
                    ep,
                    "--run",
                    run,
                    "--id",
                    str(i),
                    "--checkpoint-dir",
                    str(out),
                    "--zenoh-config",
                    str(sec / f"agent-{i}.json5"),
                )
            )
    op = sec / "operator.json5"
    wait_until(lambda: (status(ep, run, op) or {}).get("tick", 0) > 250, 60, "the secured fleet to run")
    st = status(ep, run, op)
    assert st["agents_alive"] == 2 and st["rejected_messages"] == 0

    # no credentials: no session, or one whose messages never reach the world
    anon = intrude(ep, run, "--act-as", "0", "--command", "stop")
    assert anon["replies"] == []
    # agent 1 (or the host), authenticated, on agent 0's act key and on the command key:
    # dropped by the router
    user = "host-h0.json5" if hosts else "agent-1.json5"
    rogue = intrude(ep, run, "--zenoh-config", str(sec / user), "--act-as", "0", "--command", "stop")
    assert rogue["opened"] and rogue["replies"] == []
    later = status(ep, run, op)
    assert later["rejected_messages"] == 0 and later["tick"] > st["tick"] and not later["done"]
    # issue 13: a forged token (a stranger's host for agent 0, a phantom agent) and forged
    # events and sense, from an authenticated learner: the router drops them all
    forger = intrude(
        ep,
        run,
        "--zenoh-config",
        str(sec / user),
        "--token",
        "alive/agent/0/host/evil",
        "--token",
        "alive/agent/77",
        "--forge-events",
        "--forge-sense",
        "0",
    )
    assert forger["opened"]
    after = status(ep, run, op)
    assert after["rejected_messages"] == 0 and after["agents_alive"] == 2 and after["tick"] > later["tick"]
    if not hosts:
        # control: agent 1 on its own key does reach the world (which refuses the absurd tick)
        own = intrude(ep, run, "--zenoh-config", str(sec / "agent-1.json5"), "--act-as", "1")
        assert own["opened"]
        wait_until(
            lambda: (status(ep, run, op) or {}).get("rejected_messages", 0) == 1,
            10,
            "the world to count agent 1's own (absurd) action",
        )
    world.send_signal(signal.SIGTERM)
    # (communicate, not wait: it reads the world's pipes, which a world that logs much under
    # load would otherwise fill and block on, never exiting)
    _, err = world.communicate(timeout=60)
    assert world.returncode == 0, err[-2000:]
    print(f"anonymous: {anon}; rogue agent: {rogue}")
