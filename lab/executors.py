"""Where the runs of `fleet experiment` and `fleet sweep` execute: this machine's process pool
(``local``, the default) or a Dask cluster (``dask``: the ``cluster`` extra).

Every run is a pure function of its configuration (lockstep: same configuration, same digest),
so a run's figures do not depend on where it ran: an executor only decides where. Both take
a ``{key: payload}`` map and a job function, and call ``done(key, result)`` once per key as
runs finish, in the calling process (which writes the run's files: docs/cluster.md says what
travels). A worker that dies mid-run costs that run's attempt, never the sweep: the run is
retried (Dask reschedules it on another worker; the local pool is rebuilt for the runs not yet
done), and a result is taken once per key, however often its run was attempted.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from fleet.wire.errors import ConfigError, RunError

__all__ = [
    "ATTEMPTS",
    "DaskExecutor",
    "Done",
    "EXECUTORS",
    "LocalExecutor",
    "NO_HTTP_ROUTES",
    "make_executor",
    "where",
]

#: Dask's configuration for the HTTP servers its scheduler and workers always start: no routes.
NO_HTTP_ROUTES = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}

log = logging.getLogger("fleet.executors")

EXECUTORS = ("local", "dask")

#: Attempts of a run whose worker died before it gives up (a run that itself fails is not retried:
#: it would fail again, being a pure function of its configuration).
ATTEMPTS = 3

Done = Callable[[str, dict], None]


def where() -> str:
    """Where this code runs: the Dask worker's address, else host:pid."""

    if "distributed" in sys.modules:
        try:
            from distributed import get_worker  # lazy: an optional extra

            return get_worker().address
        except (ValueError, ImportError):
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def _worker_signals() -> None:
    """A worker process leaves Ctrl-C to the sweep, which stops it (no traceback per worker), and
    dies of SIGTERM, the pool's terminate(): a forked worker inherits the command's own handler,
    which would turn it into a KeyboardInterrupt its job returns (the worker then waits for more
    work, and a sweep told to stop waits for it)."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class LocalExecutor:
    """``jobs`` worker processes of this machine (concurrent.futures)."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self.retried = 0

    def describe(self) -> str:
        return f"local, {self.jobs} processes"

    def run(self, fn: Callable[[dict], dict], items: dict[str, dict], done: Done) -> None:
        pending = dict(items)
        attempts = 0
        while pending:
            attempts += 1
            pool = ProcessPoolExecutor(max_workers=min(self.jobs, len(pending)), initializer=_worker_signals)
            try:
                futures = {pool.submit(fn, p): k for k, p in pending.items()}
                for fut in as_completed(futures):
                    k = futures[fut]
                    r = fut.result()
                    pending.pop(k, None)
                    done(k, r)
                pool.shutdown()
            except BaseException as e:
                # Ctrl-C, a run that failed, a dead worker: the runs in progress are dropped (the
                # ones done are saved), their processes stopped, not waited for
                procs = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    if proc.is_alive():
                        proc.terminate()
                for proc in procs:
                    proc.join(5)
                    if proc.is_alive():  # (stuck where SIGTERM cannot reach it: no sweep waits on it)
                        proc.kill()
                        proc.join(5)
                if not isinstance(e, BrokenProcessPool):
                    raise
                if attempts >= ATTEMPTS:
                    raise RunError(
                        f"worker processes died {attempts} times; {len(pending)} runs not done "
                        "(the ones done are saved: run the same command again for the rest)"
                    ) from None
                self.retried += len(pending)
                log.warning("a worker process died: %d runs not done are run again", len(pending))

    def close(self) -> None:
        pass


class DaskExecutor:
    """A Dask cluster: the scheduler at ``scheduler`` (``tcp://host:8786``, ``tls://...`` with
    ``security``), or without one a LocalCluster of ``jobs`` single-threaded worker processes on
    127.0.0.1, whose every connection is TLS with a certificate made for it (nobody else on the
    machine can submit work to it)."""

    name = "dask"

    def __init__(
        self, jobs: int, scheduler: str | None = None, tls: dict | None = None, connect_timeout: float = 20.0
    ) -> None:
        if scheduler is not None:  # the arguments first: a mistake is named whether or not the extra is there
            _check_scheduler(scheduler)
            _check_tls(scheduler, tls or {})
        try:
            import dask  # lazy: an optional extra
            import distributed  # lazy: an optional extra
        except ImportError:
            raise ConfigError(
                "--executor dask needs the cluster extra: pip install 'fleet[cluster]'"
            ) from None
        self.jobs, self.scheduler, self.cluster = jobs, scheduler, None
        self.retried = 0
        # (Dask logs a lost connection's traceback; the sweep says what happened in one line)
        for name in [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"] + [
            "distributed"
        ]:
            logging.getLogger(name).setLevel(logging.CRITICAL)
        if scheduler is None:
            security = _temporary_security()
            # Dask's nodes always serve HTTP (dashboard_address=None means port 8787, not none): no
            # dashboard, no routes (every request a 404), on a free port of the loopback
            with dask.config.set(NO_HTTP_ROUTES):
                self.cluster = distributed.LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:0",
                    scheduler_kwargs={"dashboard": False},
                    protocol="tls" if security is not None else "tcp",
                    security=security,
                    silence_logs=logging.ERROR,
                )
            self.client = distributed.Client(self.cluster, security=security)
        else:
            _check_scheduler(scheduler)
            security = _security(scheduler, tls or {})
            try:
                self.client = distributed.Client(scheduler, security=security, timeout=connect_timeout)
            except (OSError, TimeoutError) as e:
                raise ConfigError(
                    f"cannot reach the Dask scheduler at {scheduler}: {type(e).__name__}: "
                    f"{str(e).splitlines()[0][:160] if str(e) else 'no answer'}"
                ) from None

    def describe(self) -> str:
        n = len(self.client.scheduler_info().get("workers", {}))
        at = self.scheduler or "a LocalCluster on 127.0.0.1"
        return f"dask at {at}, {n} workers"

    def run(self, fn: Callable[[dict], dict], items: dict[str, dict], done: Done) -> None:
        from distributed import as_completed as dask_completed  # lazy: an optional extra

        # a run's key is its configuration's hash: the scheduler never holds two of one run
        futures = {
            self.client.submit(fn, p, key=f"fleet-run-{k}", pure=False, retries=0): k
            for k, p in items.items()
        }
        try:
            for fut in dask_completed(list(futures)):
                k = futures[fut]
                try:
                    r = fut.result()
                except Exception as e:  # a worker lost too often, a lost scheduler
                    if self.client.status != "running":
                        raise RunError(
                            f"lost the Dask scheduler at {self.scheduler or 'the LocalCluster'}; the runs "
                            "done are saved: run the same command again for the rest"
                        ) from None
                    if type(e).__name__ in (
                        "KilledWorker",
                        "CancelledError",
                        "FutureCancelledError",
                        "CommClosedError",
                        "TimeoutError",
                        "OSError",
                    ):
                        raise RunError(
                            f"the Dask cluster lost the run {k[:12]} ({type(e).__name__}: its workers died "
                            "too often); the runs done are saved: run the same command again for the rest"
                        ) from None
                    raise
                done(k, r)
                # taken: the scheduler may forget it (a worker lost later is not asked for it again)
                fut.release()
        except BaseException:  # Ctrl-C, a lost cluster: nothing of this sweep stays queued there
            try:
                self.client.cancel(list(futures), force=True)
            except Exception:  # a scheduler already gone
                pass
            raise

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=20)


def _check_scheduler(address: str) -> None:
    proto, sep, rest = address.partition("://")
    if not sep or proto not in ("tcp", "tls") or not rest:
        raise ConfigError(f"--scheduler must be tcp://HOST:PORT or tls://HOST:PORT, got {address!r}")


def _check_tls(address: str, tls: dict) -> bool:
    """The --tls-* files fit the scheduler's protocol (all three for tls://, none for tcp://);
    whether it is tls://."""
    files = {k: v for k, v in tls.items() if v is not None}
    if not address.startswith("tls://"):
        if files:
            raise ConfigError("--tls-ca-file, --tls-cert and --tls-key need a tls:// --scheduler")
        return False
    missing = [f"--{k.replace('_', '-')}" for k in ("tls_ca_file", "tls_cert", "tls_key") if not tls.get(k)]
    if missing:
        raise ConfigError(f"a tls:// scheduler needs {', '.join(missing)}")
    for k, v in files.items():
        if not os.path.isfile(v):
            raise ConfigError(f"--{k.replace('_', '-')}: no such file: {v}")
    return True


def _security(address: str, tls: dict):
    """Dask's Security for a tls:// scheduler from the --tls-* files (every one of them needed);
    none for tcp:// (docs/cluster.md: keep such a cluster on a private network)."""
    if not _check_tls(address, tls):
        return None
    from distributed.security import Security  # lazy: an optional extra

    return Security(
        tls_ca_file=str(tls["tls_ca_file"]),
        tls_client_cert=str(tls["tls_cert"]),
        tls_client_key=str(tls["tls_key"]),
        require_encryption=True,
    )


def _temporary_security():
    """Mutual TLS with a certificate made for this cluster (needs ``cryptography``, in the extra);
    None where it is missing (then the LocalCluster is plain TCP on 127.0.0.1, with a warning)."""
    try:
        from distributed.security import Security  # lazy: an optional extra

        return Security.temporary()
    except ImportError:
        log.warning("cryptography is not installed: the local Dask cluster runs without TLS")
        return None


def make_executor(kind: str, jobs: int, scheduler: str | None = None, tls: dict | None = None):
    """The executor ``kind`` (``local`` or ``dask``), refusing what cannot work in one line."""
    if kind not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
    if jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, got {jobs}")
    if kind == "local":
        if scheduler is not None or any(v is not None for v in (tls or {}).values()):
            raise ConfigError("--scheduler and --tls-* need --executor dask")
        return LocalExecutor(jobs)
    return DaskExecutor(jobs, scheduler, tls)
