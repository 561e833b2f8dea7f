"""`fleet run --transport zenoh`: 1 world + 1 monitor + N agents as separate OS processes.

The supervisor spawns every process in its own session (so a terminal's Ctrl-C reaches
only the supervisor), opens its own Zenoh session only after spawning (never before a
fork), shows progress from the monitor's status, and ends the run: it stops the world,
whose ``done`` message makes the agents checkpoint, report and exit and the monitor write
summary.json. Whatever is still running 5 s after the end is killed.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import threading
import time

from fleet.agent.learner import LEARNERS
from fleet.agent.options import OPTIONS as LEARNER
from fleet.monitor.options import OPTIONS as MONITOR
from fleet.monitor.rundir import RunDir
from fleet.options import to_argv
from fleet.run.progress import Progress
from fleet.runtime import open_log
from fleet.wire.errors import ConfigError, RunError
from fleet.wire.keys import Keys
from fleet.wire.messages import DONE_LINGER_S
from fleet.wire.spec import RunSpec
from fleet.wire.transport import (
    check_endpoint,
    check_listen_free,
    free_port,
    loopback_of,
    make_config,
    open_session,
    query_status,
    wait_listening,
)
from fleet.world.options import OPTIONS as WORLD
from fleet.world.options import SPEC as SPEC_OPTION

__all__ = [
    "Fleet",
    "MAX_RESTARTS",
    "SHUTDOWN_S",
    "run_fleet",
]

SHUTDOWN_S = 5.0
#: A process that dies this many times in a row ends the run (a crash loop is not a run).
MAX_RESTARTS = 5


class Fleet:
    """The child processes of one run."""

    def __init__(
        self,
        spec: RunSpec,
        listen: str | None,
        zenoh_config: str | None = None,
        join_timeout: float = 60.0,
        agent_timeout: float = 2.0,
        dashboard_port: int | None = None,
        agents_per_process: int = 1,
        dashboard_token: str | None = None,
        read_only: bool = False,
        record: bool = False,
        batch: str = "auto",
        monitor_nice: int = 0,
    ) -> None:
        self.spec = spec
        self.monitor_nice = monitor_nice
        self.batch = batch
        self.record = record
        self.out = spec.out_dir
        self.listen = check_endpoint(listen) if listen else f"tcp/127.0.0.1:{free_port()}"
        check_listen_free(self.listen)
        self.connect = loopback_of(self.listen)
        self.zenoh_config = zenoh_config
        self.join_timeout = join_timeout
        self.agent_timeout = agent_timeout
        self.dashboard_port = dashboard_port
        self.read_only = read_only
        # the dashboard's secret: a fresh one per run unless given; to the monitor by its environment
        # (not its command line, which every local user can read)
        self.dashboard_token = dashboard_token or (None if read_only else secrets.token_urlsafe(18))
        self.agents_per_process = max(1, int(agents_per_process))
        self.procs: dict[str, subprocess.Popen] = {}
        self.agent_args: dict[str, tuple[str, list[str]]] = {}  # name -> (module, args)
        self.spawned = 0
        self.restarts = 0
        self._pending: dict[str, float] = {}  # agent -> time of its next restart
        self._failures: dict[str, int] = {}
        self._logs: list = []

    def _spawn(self, name: str, module: str, *args: str) -> subprocess.Popen:
        logs = self.out / "logs"
        try:
            if not logs.is_symlink():
                logs.mkdir(parents=True, exist_ok=True)
            f = open_log(logs / f"{name}.log")
        except OSError as e:
            raise ConfigError(f"cannot write the run's logs: {e}") from None
        self._logs.append(f)
        cmd = [sys.executable, "-m", module, *args]
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "FLEET_PARENT_PID": str(os.getpid())}
        if module == "fleet.monitor.node" and self.dashboard_token:
            env["FLEET_DASHBOARD_TOKEN"] = self.dashboard_token
        if module in ("fleet.agent.node", "fleet.host.node"):
            env.setdefault("MALLOC_ARENA_MAX", "2")  # zenoh's threads would each get an arena
        p = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT, start_new_session=True, env=env
        )
        self.procs[name] = p
        self.spawned += 1
        return p

    def start(self) -> None:
        out = RunDir(self.out)
        cfg = out.write_json("config.json", self.spec.to_dict())
        (self.out / "qtables").mkdir(parents=True, exist_ok=True)
        zc = {"zenoh_config": self.zenoh_config}
        wargs = [
            *to_argv((SPEC_OPTION,), spec=cfg),
            *to_argv(
                WORLD,
                listen=self.listen,
                join_timeout=self.join_timeout,
                agent_timeout=self.agent_timeout,
                wait_monitor=True,
                **zc,
            ),
        ]
        # a restarted world resumes from its own checkpoint; the others reconnect by themselves
        self.agent_args["world"] = (
            "fleet.world.node",
            [*wargs, *to_argv(WORLD, join_timeout=10, resume=True)],
        )
        self._spawn("world", "fleet.world.node", *wargs)
        margs = to_argv(
            MONITOR,
            connect=[self.connect],
            run=self.spec.run,
            out=self.out,
            dashboard=self.dashboard_port is not None,
            port=self.dashboard_port,
            read_only=self.read_only,
            record=self.record,
            nice=self.monitor_nice,
            **zc,
        )
        self.agent_args["monitor"] = (
            "fleet.monitor.node",
            [*margs, *to_argv(MONITOR, resume=True)],
        )  # continues the files
        self._spawn("monitor", "fleet.monitor.node", *margs)
        assigns = self.spec.world.allocation == "mediator" and bool(self.spec.world.scenario)
        if self.spec.learner.mediated or assigns:  # the mediator: restarted like the others if it dies
            from fleet.mediator.options import OPTIONS as MEDIATOR  # lazy: only when this feature is on

            dargs = to_argv(
                MEDIATOR,
                connect=[self.connect],
                run=self.spec.run,
                steer=self.spec.learner.mediation == "steer",
                advise=self.spec.learner.mediated,
                **zc,
            )
            self.agent_args["mediator"] = ("fleet.mediator.node", dargs)
            self._spawn("mediator", "fleet.mediator.node", *dargs)
        n, k = self.spec.world.n_agents, self.agents_per_process
        common = dict(
            connect=[self.connect],
            run=self.spec.run,
            checkpoint_dir=self.out / "qtables",
            initial=self.spec.qtables_in,
            **zc,
        )
        if self.spec.learner.learner not in LEARNERS:  # a plug-in loads from the command line only
            common["learner"] = self.spec.learner.learner
        for first in range(0, n, k):
            if k == 1:
                name, module, args = (
                    f"agent-{first}",
                    "fleet.agent.node",
                    to_argv(LEARNER, id=first, **common),
                )
            else:
                name, module = f"host-{first}", "fleet.host.node"
                args = to_argv(
                    LEARNER,
                    ids=f"{first}-{min(n, first + k) - 1}",
                    host_id=f"h{first}",
                    batch=self.batch,
                    **common,
                )
            self.agent_args[name] = (module, args)  # a restart resumes from the learner's checkpoint
            self._spawn(name, module, *args, *to_argv(LEARNER, resume=False))

    def restart_dead(self, now: float) -> None:
        """Restart agents, learner hosts and the monitor whose process died (non-zero exit or a
        signal), with back-off (0.5 s, 1 s, 2 s, ... 10 s). A restarted learner resumes from its
        own last checkpoint; a restarted monitor continues the run directory."""
        for name, (module, args) in self.agent_args.items():
            p = self.procs[name]
            if p.poll() is None or p.returncode == 0:
                continue  # running, or it exited cleanly (told to stop by the world's done)
            if name in ("monitor", "world") and p.returncode > 0:
                continue  # it failed by itself (bad configuration): run_fleet reports that
            if p.returncode == 2:  # it refused its input, or its learner failed: a restart would again
                raise RunError(
                    f"{name} stopped (exit 2): {self.last_line(name).removeprefix('fleet: error: ')}"
                )
            if name not in self._pending:
                n = self._failures.get(name, 0)
                if n >= MAX_RESTARTS:
                    raise RunError(f"{name} died {n + 1} times; see {self.out}/logs/{name}.log")
                self._failures[name] = n + 1
                self._pending[name] = now + min(10.0, 0.5 * 2**n)
            elif now >= self._pending[name]:
                del self._pending[name]
                self._spawn(name, module, *args)
                self.restarts += 1

    def last_line(self, name: str) -> str:
        """The last line a process wrote to its log (its one-line error)."""
        try:
            lines = (self.out / "logs" / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return "no log"
        return lines[-1] if lines else "no output"

    def signal_all(self, sig: int, names: list[str] | None = None) -> None:
        for n in names if names is not None else list(self.procs):
            p = self.procs[n]
            if p.poll() is None:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass

    def wait_all(self, deadline: float) -> None:
        for p in self.procs.values():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                p.wait(left)
            except subprocess.TimeoutExpired:
                break

    def close(self) -> None:
        """Nothing of this fleet is left running after this."""
        self.signal_all(signal.SIGKILL)
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                pass
        for f in self._logs:
            f.close()


def run_fleet(
    spec: RunSpec,
    listen: str | None = None,
    stop: threading.Event | None = None,
    progress: bool = True,
    zenoh_config: str | None = None,
    join_timeout: float = 60.0,
    agent_timeout: float = 2.0,
    on_start=None,
    dashboard_port: int | None = None,
    dashboard_token: str | None = None,
    read_only: bool = False,
    restart: bool = True,
    agents_per_process: int = 1,
    record: bool = False,
    batch: str = "auto",
    monitor_nice: int = 0,
) -> dict:
    """Run a whole fleet as OS processes; return the summary the monitor wrote. ``batch`` goes to
    learner hosts (``agents_per_process`` > 1); ``monitor_nice`` lowers the CPU priority of the
    monitor's aggregating thread."""
    stop = stop or threading.Event()
    if dashboard_port == 0:
        dashboard_port = free_port()
    fleet = Fleet(
        spec,
        listen,
        zenoh_config,
        join_timeout,
        agent_timeout,
        dashboard_port,
        agents_per_process,
        dashboard_token,
        read_only,
        record,
        batch,
        monitor_nice,
    )
    prog = Progress(spec.total_ticks, spec.world.tick_rate, enabled=progress)
    carriers = len(range(0, spec.world.n_agents, fleet.agents_per_process))
    what = (
        f"{spec.world.n_agents} agent processes"
        if fleet.agents_per_process == 1
        else f"{spec.world.n_agents} agents on {carriers} learner hosts"
    )
    sys.stderr.write(
        f"fleet {spec.run}: world listening on {fleet.listen}, {what}, logs in {fleet.out / 'logs'}\n"
    )
    if dashboard_port is not None:
        token = f"?token={fleet.dashboard_token}" if fleet.dashboard_token else ""
        sys.stderr.write(f"fleet {spec.run}: dashboard at http://127.0.0.1:{dashboard_port}/{token}\n")
    t_start = time.monotonic()
    stopping_at = None
    try:
        fleet.start()
        if on_start is not None:
            on_start(fleet)
        if stop.is_set():  # stopped while spawning: nothing ran, so nothing to wait for
            stopping_at = time.monotonic()
            fleet.signal_all(signal.SIGTERM)
            fleet.wait_all(stopping_at + 2.0)
            raise RunError("stopped before the run began: no summary")
        world, monitor = fleet.procs["world"], fleet.procs["monitor"]
        # the world may be slow to listen on a loaded machine: wait for it while it lives, up to
        # --join-timeout, then connect (Zenoh's own connect timeout is 10 s)
        if not wait_listening(fleet.connect, join_timeout, lambda: fleet.procs["world"].poll() is None, stop):
            if stop.is_set():  # (as a stop while spawning: nothing ran)
                stopping_at = time.monotonic()
                raise RunError("stopped before the run began: no summary")
            code = fleet.procs["world"].poll()
            why = (
                f"the world exited with code {code} before listening (see {fleet.out / 'logs' / 'world.log'})"
                if code is not None
                else f"the world did not listen on {fleet.connect} within {join_timeout:g} s"
            )
            raise RunError(why)
        conf = make_config("client", connect=[fleet.connect], config_file=zenoh_config)
        with open_session(conf) as session:
            keys = Keys(spec.run)
            last_q = 0.0
            while True:
                if stop.is_set() and stopping_at is None:
                    stopping_at = time.monotonic()
                    fleet.signal_all(signal.SIGTERM, ["world"])
                world = fleet.procs["world"]  # (a restarted one, maybe)
                if world.poll() is not None and world.returncode < 0 and restart and stopping_at is None:
                    fleet.restart_dead(time.monotonic())  # killed: it comes back from its checkpoint
                    stop.wait(0.1)
                    continue
                if world.poll() is not None:
                    break
                monitor = fleet.procs["monitor"]  # (a restarted one, maybe)
                if monitor.poll() is not None and monitor.returncode < 0 and restart and stopping_at is None:
                    pass  # killed: restart_dead brings it back, and it continues the files
                elif monitor.poll() is not None:
                    if monitor.returncode != 0:
                        raise RunError(
                            f"the monitor failed (code {monitor.returncode}); see "
                            f"{fleet.out}/logs/monitor.log"
                        )
                    # the monitor got the world's done and finished first: the world is exiting,
                    # once its learners have left (DONE_LINGER_S)
                    try:
                        world.wait(SHUTDOWN_S + DONE_LINGER_S)
                    except subprocess.TimeoutExpired:
                        pass
                    break
                if stopping_at is not None and time.monotonic() - stopping_at > SHUTDOWN_S:
                    break
                if restart and stopping_at is None:
                    fleet.restart_dead(time.monotonic())
                now = time.monotonic()
                if progress and now - last_q >= 1.0:
                    last_q = now
                    st = query_status(session, keys, timeout=0.5)
                    if st:
                        prog.update(
                            st["tick"],
                            {
                                "alive": st["agents_alive"],
                                "collisions": st["collisions"],
                                "leaves": st["leaves"],
                                "misses": st["deadline_misses"],
                            },
                            force=True,
                        )
                stop.wait(0.1)
        prog.done()
        if stopping_at is not None:
            # asked to stop: the world is done; the others stop too, even those still starting
            # (which never heard the world's done), flushing their checkpoints
            fleet.signal_all(signal.SIGTERM, [n for n in fleet.procs if n != "world"])
        world = fleet.procs["world"]
        if world.poll() is None:
            fleet.signal_all(signal.SIGKILL, ["world"])
            raise RunError(f"the world did not stop within {SHUTDOWN_S:g} s; see {fleet.out}/logs/world.log")
        if world.returncode != 0:
            raise RunError(
                f"the world process failed (code {world.returncode}); see {fleet.out}/logs/world.log"
            )
        deadline = (stopping_at or time.monotonic()) + SHUTDOWN_S
        fleet.wait_all(deadline)
        monitor = fleet.procs["monitor"]
        if monitor.poll() is None:
            if stopping_at is not None and not (fleet.out / "series.csv").exists():
                raise RunError("stopped before the run began: no summary")  # (the rest is killed below)
            raise RunError(
                f"the monitor did not finish within {SHUTDOWN_S:g} s; see {fleet.out}/logs/monitor.log"
            )
        path = fleet.out / "summary.json"
        if not path.exists():
            if stopping_at is not None:
                raise RunError("stopped before the run began: no summary")
            raise RunError(f"the monitor wrote no summary; see {fleet.out}/logs/monitor.log")
        summary = json.loads(path.read_text())
    finally:
        fleet.signal_all(signal.SIGTERM)
        # whatever is still running gets 2 s more, but not past the shutdown deadline of a stop
        # (a process still opening its session, with the world gone, would wait for its timeout)
        until = time.monotonic() + 2.0
        if stopping_at is not None:
            until = min(until, max(time.monotonic(), stopping_at + SHUTDOWN_S))
        fleet.wait_all(until)
        fleet.close()
    summary["processes"] = fleet.spawned
    summary["restarts"] = fleet.restarts
    summary["launch_seconds"] = round(time.monotonic() - t_start, 3)
    RunDir(fleet.out).write_json("summary.json", summary)
    return summary
