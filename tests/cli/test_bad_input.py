"""Every bad option is a clean refusal: exit 2, one `fleet: error:` line, no traceback, no hang,
and nothing started (issue 13, item 9: each of these once gave a traceback, a wrong exit code, a
hang or a misleading error)."""

import socket
import subprocess
import sys
import time

import pytest

from tests.wire.test_scenario import GOOD

pytestmark = pytest.mark.process  # each case starts `fleet` as a process of its own

ROOT_FILE = __file__


def fleet(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def busy_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    yield s.getsockname()[1]
    s.close()


RUN = ["run", "--duration", "1", "--no-progress"]
#: A scenario file with a pickup, a dropoff and a wall (tests/wire/test_scenario.py has each field's case)
SCENARIO = GOOD
#: The bad scenarios the issue names: (file, text)
BAD_SCENARIOS = {
    "sc-no-dropoff.toml": SCENARIO.replace('role = "dropoff"', 'role = "pickup"\nrate = 1'),
    "sc-missing-station.toml": SCENARIO + '[lanes]\nedges = [["in", "gate-9"]]\n',
    "sc-in-wall.toml": SCENARIO.replace("at = [40, 40]", "at = [200, 100]"),
    "sc-unknown.toml": SCENARIO.replace("rate = 60", "rate = 60\ncolour = 3"),
    "sc-negative.toml": SCENARIO.replace("rate = 60", "rate = -1"),
    "sc-nan.toml": SCENARIO.replace("rate = 60", "rate = nan"),
}
CASES = [
    (RUN + ["--scenario", "{tmp}/sc-no-dropoff.toml"], "stations: no dropoff station"),
    (
        RUN + ["--scenario", "{tmp}/sc-missing-station.toml"],
        "lanes.edges[0]: 'gate-9' is no waypoint, station or the depot",
    ),
    (RUN + ["--scenario", "{tmp}/sc-in-wall.toml"], "station 'in' at (200, 100) is inside a wall"),
    (RUN + ["--scenario", "{tmp}/sc-unknown.toml"], "stations[0].colour: unknown field"),
    (
        RUN + ["--scenario", "{tmp}/sc-negative.toml"],
        "stations[0].rate: must be a finite number in [0, 3600], got -1",
    ),
    (
        RUN + ["--scenario", "{tmp}/sc-nan.toml"],
        "stations[0].rate: must be a finite number in [0, 3600], got nan",
    ),
    (RUN + ["--scenario", "{tmp}/none.toml"], "none.toml: no such file"),
    (RUN + ["--scenario", "hall", "--size", "500x500"], "--size and --scenario: the scenario sets it"),
    (RUN + ["--scenario", "hall", "--allocation", "auction"], "--allocation"),
    (RUN + ["--learner", "../evil:X"], "a dotted module name"),
    (["mediator", "--run", "x", "--radius", "nan"], "--radius must be a positive number"),
    (["mediator", "--run", "x", "--hold", "99999"], "--hold must be in 1-1250"),
    (RUN + ["--duration", "inf"], "duration"),
    (RUN + ["--duration", "1e308"], "duration"),
    (RUN + ["--listen", "tcp/127.0.0.1:99999"], "port in 1-65535"),
    (RUN + ["--out", ROOT_FILE], "not a directory"),
    (RUN + ["--out", ROOT_FILE + "/under"], "cannot be written"),
    (RUN + ["--out", "/proc/x"], "cannot be written"),
    (RUN + ["--out", "/dev/null"], "not a directory"),
    (RUN + ["--seed", "18446744073709551616"], "seed"),
    (RUN + ["--checkpoint-every", "100000000000000000000"], "checkpoint interval"),
    (RUN + ["--wait-ticks", "100000000000000000000"], "wait_ticks"),
    (RUN + ["--clock", "lockstep", "--agent-timeout", "inf"], "--agent-timeout"),
    (RUN + ["--tick-rate", "1e-300"], "tick_rate"),
    (RUN + ["--tick-rate", "1e300"], "tick_rate"),
    (RUN + ["--obstacle-radius", "1e308"], "obstacle_radius"),
    (RUN + ["--border-spacing", "1e-300"], "border_spacing"),
    (RUN + ["--border-spacing", "0.001"], "border_spacing"),
    (RUN + ["--speed", "1e308"], "speed"),
    (RUN + ["--agents", "100000", "--transport", "inproc"], "do not fit"),
    (RUN + ["--agents", "100000", "--size", "40000x40000"], "more than this machine holds"),
    (RUN + ["--dashboard-token", "short"], "at least 16"),
    (RUN + ["--monitor-nice", "20"], "--monitor-nice must be in 0-19"),
    (RUN + ["--goal"], "--goal needs a --scenario with stations"),
    (RUN + ["--intents-ahead"], "intents_ahead reads negotiation's intents: give --negotiate"),
    (RUN + ["--learner", "reactive"], "--learner reactive needs a --scenario with stations"),
    (RUN + ["--shaping", "nan"], "shaping must be a number in [0, 1000]"),
    (RUN + ["--negotiate", "--rotate-ticks", "0"], "rotate_ticks must be an integer in 1-1000000, got 0"),
    (RUN + ["--yield-by", "fly"], "--yield-by must be one of wait, turn"),
    (RUN + ["--priority", "age"], "--priority must be one of id, rotating"),
    (RUN + ["--monitor-nice", "-1"], "--monitor-nice must be in 0-19"),
    (RUN + ["--monitor-nice", "5", "--transport", "inproc"], "needs --transport zenoh"),
    (["monitor", "--run", "r", "--connect", "tcp/127.0.0.1:1", "--nice", "25"], "--nice must be in 0-19"),
    (RUN + ["--agents", "5000"], "at most 1776 fit"),
    (RUN + ["--agents", "5000", "--transport", "inproc"], "cannot each get a spot 25 px from the others"),
    (["world", "--agents", "3000", "--size", "1000x1000", "--listen", "tcp/127.0.0.1:1"], "at most 1976 fit"),
    (["command", "remove_obstacle", "1e30", "--run", "r", "--connect", "tcp/127.0.0.1:1"], "finite numbers"),
    (["status", "--run", "r", "--connect", "tcp/127.0.0.1:1", "--timeout", "inf"], "--timeout"),
    (["status", "--run", "r", "--connect", "tcp/127.0.0.1:1", "--timeout", "nan"], "--timeout"),
    (["status", "--run", "r", "--connect", "tcp/127.0.0.1:1", "--timeout", "-1"], "--timeout"),
    (["status", "--run", "r", "--connect", "tcp/127.0.0.1:1", "--timeout", "1e300"], "--timeout"),
    (["world", "--agents", "2", "--admit-ids", "1-x"], "agent ids"),
    (["world", "--agents", "2", "--join-timeout", "inf"], "--join-timeout"),
    (["monitor", "--run", "r", "--connect", "tcp/127.0.0.1:99999"], "port in 1-65535"),
    (RUN + ["--listen", "tcp/999.1.1.1:1"], "cannot listen on tcp/999.1.1.1:1"),
    (RUN + ["--config", "{tmp}/unknown.toml"], "'nope' is not an option of this command"),
    (RUN + ["--config", "{tmp}/wrong.toml"], "agents = 'many' is not a whole number"),
    (RUN + ["--config", "{tmp}/missing.toml"], "no such file"),
    (RUN + ["--config", "{tmp}/deep.json"], "not valid TOML"),
    (["video", "{tmp}", "--out", "/proc/version"], "--out /proc/version: cannot write it"),
    (["video", "{tmp}", "--out", "{tmp}"], "is a directory"),
    (["video", "{tmp}", "--out", ""], "--out needs a file name"),
    (["bench", "--plot", "/proc/x.png"], "--plot /proc/x.png: cannot write it"),
    (["bench", "--plot", "{tmp}"], "is a directory"),
    (["run", "--duration", "1", "--qtables", "{tmp}/links"], "a link to nothing"),
    (["sweep", "--grid", "{tmp}/deep.json", "--out", "{tmp}/sw"], "nested too deep"),
    (
        [
            "sweep",
            "--grid",
            "agents="
            + ",".join(map(str, range(1, 101)))
            + " tick-rate="
            + ",".join(str(v) for v in range(100, 201)),
            "--out",
            "{tmp}/sw",
        ],
        "more than a sweep runs",
    ),
]


@pytest.mark.parametrize(
    "args,msg",
    CASES,
    ids=lambda a: " ".join(a[len(RUN) :] if a[:4] == RUN else a) if isinstance(a, list) else a,
)
def test_a_bad_option_is_one_line_and_exit_2(tmp_path, args, msg):
    (tmp_path / "links").mkdir()
    (tmp_path / "links" / "agent-0.qtable").symlink_to(tmp_path / "nowhere")  # a dangling link
    (tmp_path / "deep.json").write_text("[" * 30_000 + "]" * 30_000)
    (tmp_path / "unknown.toml").write_text("nope = 1\n")
    (tmp_path / "wrong.toml").write_text('agents = "many"\n')
    for name, text in BAD_SCENARIOS.items():
        (tmp_path / name).write_text(text)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if args[:1] == ["run"] and "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    t0 = time.monotonic()
    r = fleet(*args)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr[-2000:]
    assert len(err) == 1 and err[0].startswith("fleet: error:") and msg in err[0], r.stderr
    assert "Traceback" not in r.stderr and time.monotonic() - t0 < 30
    assert not (tmp_path / "out" / "logs").exists()  # nothing was started


def test_a_bad_listen_endpoint_leaves_no_run_directory(tmp_path):
    r = fleet(*RUN, "--listen", "tcp/999.1.1.1:1", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and not (tmp_path / "out").exists()


def test_a_log_planted_as_a_symbolic_link_is_not_followed(tmp_path):
    (tmp_path / "out" / "logs").mkdir(parents=True)
    (tmp_path / "out" / "logs" / "world.log").symlink_to(tmp_path / "victim")
    r = fleet(*RUN, "--agents", "2", "--obstacles", "5", "--no-dashboard", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "is a symbolic link" in r.stderr.strip().splitlines()[-1], r.stderr[-1000:]
    assert not (tmp_path / "victim").exists()


def test_a_busy_dashboard_port_is_refused_before_anything_starts(tmp_path, busy_port):
    r = fleet(*RUN, "--port", str(busy_port), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "not free" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "logs").exists()


def test_a_world_checkpoint_with_a_nan_width_or_a_negative_radius_cannot_resume(tmp_path):
    import msgpack

    from fleet.wire.errors import ConfigError
    from fleet.wire.world_config import WorldConfig
    from fleet.world import checkpoint
    from fleet.world.gate import TickGate
    from fleet.world.sim import World

    w = World(WorldConfig(n_agents=2, n_obstacles=5, seed=1))
    data = checkpoint.pack(checkpoint.take("r", w, TickGate(member=lambda a: True)))
    for bad in ({"width": float("nan")}, {"obs_r": [-1.0] * w.n_obstacles}, {"height": -5.0}):
        st = msgpack.unpackb(data, raw=False)
        st["world"].update(bad)
        with pytest.raises(ConfigError):
            checkpoint.restore(
                msgpack.packb(st, use_bin_type=True), "r", w.config, TickGate(member=lambda a: True)
            )


def test_the_first_ctrl_c_stops_a_long_placement(tmp_path):
    # issue 13, item 9: --agents 100000 in process spent minutes placing agents, and ignored the
    # first Ctrl-C
    import signal

    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fleet",
            *RUN,
            "--transport",
            "inproc",
            "--agents",
            "100000",
            "--obstacles",
            "0",
            "--size",
            "40000x40000",
            "--out",
            str(tmp_path / "out"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(3.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=20)
    assert p.returncode == 130 and "interrupted" in err and "Traceback" not in err
