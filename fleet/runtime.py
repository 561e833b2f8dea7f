"""What every fleet process needs of its operating system, none of it the wire's business:
signals, a watch on the parent supervisor, a quiet garbage collector, peak memory, and one
atomic-write helper for every checkpoint and result file. Stdlib only (the lean agent imports it).
"""

from __future__ import annotations

import os

__all__ = [
    "atomic_write",
    "exit_if_stuck",
    "finite",
    "interrupt_if_stuck",
    "json_text",
    "open_log",
    "peak_rss_mb",
    "quiet_gc",
    "stop_on_signals",
    "stuck_after",
    "watch_parent",
]


def open_log(path):
    """``path`` opened to append bytes, never through a symbolic link (a link planted at a log's
    place, or at its folder's, is refused: OSError), created 0644 if missing."""
    from pathlib import Path  # lazy: kept off the lean agent process

    path = Path(path)
    if path.parent.is_symlink():
        raise OSError(f"{path.parent} is a symbolic link: logs are not written through links")
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as e:
        if path.is_symlink():
            raise OSError(f"{path} is a symbolic link: logs are not written through links") from None
        raise OSError(f"{path}: {e.strerror or e}") from None
    return os.fdopen(fd, "ab")


def stop_on_signals():
    """A threading.Event that SIGINT and SIGTERM set: every process's main loop watches it
    and shuts down cleanly (sessions closed with ``with``, checkpoints flushed)."""
    import signal  # lazy: kept off the lean agent process
    import threading  # lazy: kept off the lean agent process

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def stuck_after(default: float = 30.0) -> float:
    """Seconds a stopping process may take before it is forced (exit_if_stuck,
    interrupt_if_stuck): ``default``, or FLEET_STUCK_S (1-600) where a test wants it shorter."""
    try:
        v = float(os.environ.get("FLEET_STUCK_S", default))
    except ValueError:
        return default
    return v if 1.0 <= v <= 600.0 else default


def exit_if_stuck(stop, grace: float, code: int = 3) -> None:
    """Once ``stop`` is set, give the process ``grace`` seconds to end by itself; then say so
    on stderr and exit with ``code`` at once (os._exit: a thread stuck in a callback, in code
    that is not fleet's, cannot hold it). A daemon thread: a clean exit does not wait for it."""
    import sys  # lazy: kept off the lean agent process
    import threading  # lazy: kept off the lean agent process
    import time  # lazy: kept off the lean agent process

    def watch() -> None:
        stop.wait()
        time.sleep(grace)
        sys.stderr.write(
            f"fleet: error: still running {grace:g} s after it was told to stop (a learner stuck "
            "in its step?): exiting\n"
        )
        sys.stderr.flush()
        os._exit(code)

    threading.Thread(target=watch, name="exit-if-stuck", daemon=True).start()


def interrupt_if_stuck(stop, grace: float) -> None:
    """Once ``stop`` is set, give the main thread ``grace`` seconds to end the run; then
    interrupt it with SIGINT (delivered to that thread, so that a sleep or a loop in a plug-in
    is broken into and its handler raises KeyboardInterrupt: the run's ``finally`` still writes
    what it has)."""
    import signal  # lazy: kept off the lean agent process
    import threading  # lazy: kept off the lean agent process
    import time  # lazy: kept off the lean agent process

    main = threading.main_thread().ident

    def watch() -> None:
        stop.wait()
        time.sleep(grace)
        signal.pthread_kill(main, signal.SIGINT)

    threading.Thread(target=watch, name="interrupt-if-stuck", daemon=True).start()


def watch_parent(stop, every: float = 0.5) -> None:
    """If started by `fleet run` (FLEET_PARENT_PID set), set ``stop`` once that supervisor is
    gone (even killed with SIGKILL): a fleet's processes never outlive it."""
    import os  # lazy: kept off the lean agent process
    import threading  # lazy: kept off the lean agent process

    want = os.environ.get("FLEET_PARENT_PID")
    if not want or not want.isdigit():
        return

    def watch() -> None:
        while not stop.wait(every):
            if os.getppid() != int(want):
                stop.set()
                return

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def quiet_gc() -> None:
    """For a process with a tick deadline: move everything allocated so far out of the cyclic
    GC's reach and collect young objects less often, so no collection rescans the long-lived
    structures (Q-table, obstacle lists) in the middle of a tick. Reference counting still
    frees almost everything at once; only cycles wait longer."""
    import gc  # lazy: kept off the lean agent process

    gc.collect()
    gc.freeze()
    gc.set_threshold(20_000, 50, 1000)


def peak_rss_mb() -> float:
    """This process's peak resident set size in MiB: VmHWM of /proc/self/status.

    Not getrusage's ru_maxrss: Linux carries the parent's high-water mark into it across
    fork and execve, so every child of a large parent would report the parent's size.
    """
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        pass
    import resource  # lazy: off Linux only, the best we have

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def atomic_write(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all: a temporary file beside it, fsync,
    rename. A crash mid-write leaves the previous file intact, and a reader never sees a torn
    one. Every checkpoint and result file of fleet goes through here."""
    path = os.fspath(path)
    d, name = os.path.split(path)
    if d:
        os.makedirs(d, exist_ok=True)
    tmp = os.path.join(d, f".{name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def finite(obj):
    """``obj`` with every float that is not finite (NaN, infinities) replaced by None, through
    dicts, lists and tuples: what fleet writes as JSON is valid JSON, whatever slipped in."""
    import math  # lazy: kept off the lean agent process

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def json_text(obj, indent: int | None = None) -> str:
    """``obj`` as JSON text, every figure finite (``finite``): never NaN or Infinity, which are
    not JSON and which a user's script would choke on."""
    import json  # lazy: kept off the lean agent process

    # every figure finite, the usual case: no copy (finite's took 9.5-20 ms of a 2,000-agent monitor state)
    try:
        return json.dumps(obj, indent=indent, allow_nan=False)
    except ValueError:  # a NaN or an infinity somewhere (or a cycle, which fails again below)
        return json.dumps(finite(obj), indent=indent, allow_nan=False)
