"""Zenoh configuration for every fleet process (like zenoh-python's examples/common).

One helper turns --listen / --connect / --zenoh-config into a ``zenoh.Config``: the world is a
router, agents and monitor are clients. Multicast scouting is always off and endpoints are
explicit; the default listen endpoint is loopback on a free port.
"""

from __future__ import annotations

import io
import json
import os
import socket
import sys
import time
from pathlib import Path

import zenoh

from fleet.wire.errors import ConfigError, ProtocolError, Stopped
from fleet.wire.keys import Keys
from fleet.wire.messages import decode

__all__ = [
    "check_endpoint",
    "check_listen_free",
    "check_port_free",
    "direct",
    "fetch_config",
    "free_port",
    "listened",
    "loopback_of",
    "make_config",
    "open_session",
    "query_status",
    "send_command",
    "wait_listening",
]

_logging_started = False


def direct(callback):
    """A subscriber's callback run in its link's own receiving task: no thread hop, and in
    arrival order with the session's other direct callbacks (zenoh-python's default,
    ``indirect=True``, gives each subscriber a thread of its own, and loses the order between
    two subscribers). Keep such a callback short: it holds up the link while it runs."""
    return zenoh.handlers.Callback(callback, indirect=False)


def listened(publisher) -> bool:
    """Whether any subscriber matches ``publisher`` now (Zenoh's matching status: cheap, its cost
    in docs/performance.md): a message nobody would receive need not be built. Zenoh drops such
    a put at the publisher anyway, so skipping it changes nothing any receiver sees; a
    subscriber declared since is served from the next message on, as it would be without this
    check."""
    try:
        return bool(publisher.matching_status.matching)
    except zenoh.ZError:
        return True  # (unknown: build it, as before)


def check_port_free(port: int, host: str = "127.0.0.1") -> None:
    """ConfigError if a TCP port is already taken on ``host`` (0: any free one, fine)."""
    if port == 0:
        return
    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError as e:
            raise ConfigError(f"port {port} on {host} is not free: {e.strerror}") from None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check_listen_free(ep: str) -> None:
    """ConfigError if a tcp endpoint's port is already taken on that address (or a unix
    socket's path already exists)."""
    proto, _, rest = ep.partition("/")
    if proto == "unixsock-stream":
        if os.path.exists(rest):
            raise ConfigError(f"cannot listen on {ep}: {rest} already exists")
        return
    host, _, port = rest.rpartition(":")
    if proto != "tcp" or not port.isdigit() or int(port) == 0:
        return
    host = host.strip("[]")
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as e:
            raise ConfigError(f"cannot listen on {ep}: {e.strerror}") from None


def check_endpoint(ep: str) -> str:
    """A zenoh locator such as tcp/127.0.0.1:7447; ConfigError if it is obviously wrong."""
    proto, _, rest = (ep or "").partition("/")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream") or not rest:
        raise ConfigError(f"endpoint must look like tcp/HOST:PORT, got {ep!r}")
    if proto == "unixsock-stream":
        if not rest.startswith("/") or len(rest) > 100:
            raise ConfigError(f"a unix socket endpoint must look like unixsock-stream//PATH, got {ep!r}")
        return ep
    num = port.split("#")[0]
    if not host or not num.isdigit() or not 1 <= int(num) <= 65535:
        raise ConfigError(f"endpoint must look like tcp/HOST:PORT with a port in 1-65535, got {ep!r}")
    return ep


def loopback_of(listen: str) -> str:
    """The endpoint local processes connect to for a listen endpoint (0.0.0.0 -> 127.0.0.1)."""
    proto, _, rest = listen.partition("/")
    if proto == "unixsock-stream":
        return listen  # a path: the same for everyone on this machine
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]", "::"):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


def wait_listening(endpoint: str, timeout: float, alive=lambda: True, stop=None) -> bool:
    """Wait until something listens at ``endpoint`` (a TCP connection is accepted, or a unix
    socket's path exists), for at most ``timeout`` seconds and while ``alive()`` holds (the
    process that is to listen there still runs); whether it listens. Endpoints of other
    protocols (udp, quic, ws) are not probed: True at once, and Zenoh's own timeout applies."""
    import socket  # lazy: kept off the lean agent process

    proto, _, rest = endpoint.partition("/")
    deadline = time.monotonic() + timeout
    while True:
        if proto == "unixsock-stream":
            if os.path.exists(rest):
                return True
        elif proto in ("tcp", "tls"):
            host, _, port = rest.rpartition(":")
            try:
                with socket.create_connection((host.strip("[]"), int(port.split("#")[0])), timeout=0.5):
                    return True
            except OSError:
                pass
        else:
            return True
        if not alive() or time.monotonic() >= deadline or (stop is not None and stop.is_set()):
            return False
        time.sleep(0.05)


def make_config(
    mode: str,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    config_file: str | os.PathLike | None = None,
    connect_timeout: float = 10.0,
) -> zenoh.Config:
    """A zenoh.Config for ``mode`` ("router" or "client"); a config file, when given, is the
    base and the explicit endpoints go on top. Multicast scouting is forced off."""
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise ConfigError(f"zenoh config file {str(path)!r} does not exist")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as e:
            why = " ".join(str(e).split(" at /")[0].replace("|", " ").split())  # one line
            raise ConfigError(f"zenoh config file {str(path)!r} is invalid: {why}") from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    # No shared memory: fleet messages are small, and a process killed with SIGKILL would leave
    # its segments in /dev/shm (zenoh cleans them only at some later start).
    conf.insert_json5("transport/shared_memory/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps([check_endpoint(e) for e in listen]))
    elif config_file is None:
        conf.insert_json5("listen/endpoints", "[]")
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([check_endpoint(e) for e in connect]))
    if mode == "client":
        # the first connection gives up after connect_timeout (an unreachable router is an
        # error); once connected, a client reconnects by itself if the router goes away
        conf.insert_json5("connect/timeout_ms", str(int(connect_timeout * 1000)))
    return conf


def _stdout_to_stderr_for_zenoh() -> None:
    """Zenoh's logger writes to file descriptor 1: point fd 1 at stderr and give Python's
    ``sys.stdout`` a copy of the real stdout, so that ``--json`` output stays clean."""
    sys.stdout.flush()
    real = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = io.TextIOWrapper(
        io.FileIO(real, "w"), encoding=sys.stdout.encoding, errors=sys.stdout.errors, line_buffering=True
    )


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """zenoh.open, with Zenoh's own logs only on demand (FLEET_ZENOH_LOG, a Rust log filter
    such as ``info`` or ``zenoh=debug``), sent to stderr."""
    global _logging_started
    if os.environ.get("FLEET_ZENOH_LOG") and not _logging_started:
        _stdout_to_stderr_for_zenoh()
        zenoh.init_log_from_env_or(os.environ["FLEET_ZENOH_LOG"])
        _logging_started = True
    if os.environ.get("ZENOH_RUNTIME") == "":
        del os.environ["ZENOH_RUNTIME"]  # set but empty: Zenoh would panic; its defaults apply
    try:
        return zenoh.open(conf)
    except Exception as e:
        raise ConfigError(f"cannot open a zenoh session: {str(e).split(' at /')[0]}") from None
    except BaseException as e:  # a Rust panic (pyo3's PanicException is a BaseException)
        if type(e).__name__ != "PanicException":
            raise
        hint = " (is ZENOH_RUNTIME valid?)" if os.environ.get("ZENOH_RUNTIME") else ""
        raise ConfigError(f"zenoh failed opening a session{hint}: {str(e).splitlines()[0][:200]}") from None


def fetch_config(session: zenoh.Session, keys: Keys, timeout: float = 30.0, stop=None) -> dict:
    """Ask the world's config queryable until it answers (the world may start later); Stopped
    if ``stop`` (a threading.Event) is set meanwhile."""
    t_end = time.monotonic() + timeout
    while True:
        if stop is not None and stop.is_set():
            raise Stopped("stopped before the world's configuration came")
        for reply in session.get(keys.config, timeout=1.0):
            if reply.ok is not None:
                try:
                    return decode("config", reply.ok.payload.to_bytes())
                except ProtocolError as e:
                    raise ConfigError(f"the world's configuration is invalid: {e}") from None
        if time.monotonic() > t_end:
            raise ConfigError(f"no world answered on {keys.config} within {timeout:g} s")
        time.sleep(0.2)


def query_status(session: zenoh.Session, keys: Keys, timeout: float = 2.0) -> dict | None:
    """The monitor's status, or None if no monitor answered within ``timeout``."""
    for reply in session.get(keys.status, timeout=timeout):
        if reply.ok is not None:
            try:
                return decode("status", reply.ok.payload.to_bytes())
            except ProtocolError:
                return None
    return None


def send_command(session: zenoh.Session, keys: Keys, timeout: float = 6.0, **fields) -> dict:
    """Send a runtime command to the world; its reply (``ok``, ``error``, ``result``).
    ConfigError if no world answered."""
    from fleet.wire.messages import encode  # lazy: kept off the lean agent process

    payload = encode("command", **fields)
    for reply in session.get(keys.command, payload=payload, timeout=timeout):
        if reply.ok is not None:
            try:
                return decode("reply", reply.ok.payload.to_bytes())
            except ProtocolError as e:
                raise ConfigError(f"the world's reply is invalid: {e}") from None
    raise ConfigError(f"no world of run {keys.run!r} answered within {timeout:g} s")
