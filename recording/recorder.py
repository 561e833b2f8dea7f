"""Writing recordings: ``Recorder`` (a thread that checks and writes a fleet's messages to MCAP,
as fleet.recording describes) and ``RecorderProcess`` (a Recorder in a process of its
own, ``python -m fleet.recording.recorder``, for runners that must not wait on its writes).

mcap is an optional extra (``fleet[record]``), imported only when used.
"""

from __future__ import annotations

import collections
import fcntl
import json
import logging
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack

from fleet.recording import CHUNK, FORMAT, MAX_CHANNELS, PROFILE, QUEUE, WRITE_EVERY, kind_of, tick_of
from fleet.recording.segment import import_mcap
from fleet.runtime import json_text
from fleet.wire.errors import ProtocolError
from fleet.wire.messages import SCHEMA_VERSION, decode, encode, jam_fields

__all__ = ["Recorder", "RecorderProcess", "events_from_row"]

log = logging.getLogger("fleet.recording")


class Recorder:
    """Write a run's messages to ``path`` from a thread of its own.

    ``put(topic, data, tick=None)`` only queues (Zenoh callbacks call it); the writer thread
    decodes a message whose tick is not given, drops (and counts in ``rejected``) one that is
    not a valid fleet message, and appends the rest. ``close(summary)`` writes what is queued,
    the run's summary as metadata, and the file's summary section (the index)."""

    def __init__(
        self, path: Path, run: str, tick_rate: float, recorder: str = "monitor", chunk_size: int = CHUNK
    ) -> None:
        m = import_mcap()
        from mcap.writer import CompressionType, Writer  # lazy: an optional extra

        self.path, self.tick_rate = Path(path), float(tick_rate)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._w = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile=PROFILE, library=f"fleet (mcap {getattr(m, '__version__', '?')})")
        self._w.add_metadata(
            "fleet",
            {
                "format": str(FORMAT),
                "schema": str(SCHEMA_VERSION),
                "run": run,
                "tick_rate": repr(self.tick_rate),
                "recorder": recorder,
            },
        )
        self._channels: dict[str, int] = {}
        # a deque the writer drains every WRITE_EVERY s: no wake-up (and no GIL hand-over) per message
        self._items: collections.deque = collections.deque()
        self._closing = threading.Event()
        self.messages = self.rejected = self.dropped = 0
        self.error: str | None = None  # why the file could not be finished, if it could not
        self._closed = False
        self._thread = threading.Thread(target=self._write_loop, name="recorder", daemon=True)
        self._thread.start()

    def put(self, topic: str, data: bytes, tick: int | None = None) -> None:
        if len(self._items) >= QUEUE and topic not in ("world/config", "world/done"):  # (those two: always)
            self.dropped += 1
            return
        self._items.append((topic, data, tick, time.time_ns()))

    def _write_loop(self) -> None:
        flushed = time.monotonic()
        items = self._items
        while True:
            closing = self._closing.wait(WRITE_EVERY)
            while items:
                item = items.popleft()
                try:
                    self._write(*item)
                except Exception as e:  # a message the writer cannot take is dropped, counted
                    self.rejected += 1
                    log.warning("recording: dropped a message of %s: %s: %s", item[0], type(e).__name__, e)
            if closing:
                return
            if time.monotonic() - flushed >= 1.0:  # the chunks written so far reach the disk
                self._file.flush()
                flushed = time.monotonic()

    def _write(self, topic: str, data: bytes, tick: int | None, wall_ns: int) -> None:
        kind = kind_of(topic)
        if kind is None:
            self.rejected += 1
            return
        if tick is None:
            try:
                tick = tick_of(kind, decode(kind, data))
            except (ProtocolError, KeyError, TypeError, ValueError):
                self.rejected += 1
                return
        ch = self._channels.get(topic)
        if ch is None:
            if len(self._channels) >= MAX_CHANNELS:
                self.rejected += 1  # past the file's channels: refused (a flood of made-up ids)
                return
            ch = self._channels[topic] = self._w.register_channel(topic, "msgpack", 0, {"kind": kind})
        self._w.add_message(
            ch,
            log_time=round(tick * 1e9 / self.tick_rate),
            data=data,
            publish_time=wall_ns,
            sequence=tick & 0xFFFFFFFF,
        )
        self.messages += 1

    def close(self, summary: dict | None = None) -> dict:
        """Finish the file; returns what was recorded (for the run's summary)."""
        if not self._closed:
            self._closed = True
            self._closing.set()
            self._thread.join()
            try:
                if summary is not None:
                    self._w.add_metadata("summary", {"json": json_text(summary)})
                self._w.finish()
            except Exception as e:  # the run's own figures are written whatever befell its recording
                self.error = f"{type(e).__name__}: {e}"
                log.error("recording: the file could not be finished: %s", self.error)
            finally:
                self._file.close()
        return self.figures()

    def figures(self) -> dict:
        size = self.path.stat().st_size if self.path.exists() else 0
        out = {
            "path": str(self.path),
            "messages": self.messages,
            "bytes": size,
            "rejected": self.rejected,
            "dropped": self.dropped,
        }
        if self.error:
            out["error"] = self.error
        return out


def _widen_pipe(stream) -> None:
    """Give the pipe to the recorder room for about a second of batches (Linux: up to
    ``/proc/sys/fs/pipe-max-size``, 1 MiB unprivileged), so that the runner's writes do not wait
    on the child's reads (with the default 64 KiB they did: docs/performance.md)."""
    try:
        fcntl.fcntl(stream.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
    except (ImportError, OSError, ValueError, AttributeError):
        pass  # another OS, or a lower limit: the default pipe works, only slower


class RecorderProcess:
    """A Recorder in a process of its own (``python -m fleet.recording.recorder``), for a runner
    whose interpreter must not also write (the in-process runner: its one core is the run's).
    ``put`` appends to a batch that goes down the child's stdin every ``WRITE_EVERY`` s as one
    msgpack list (one write, not one per message); the child writes it with a Recorder and, at
    ``close``, prints its figures. The same ``put``/``close``/``figures`` as Recorder. A child
    that died costs the recording, never the run: what cannot be sent is counted as dropped."""

    def __init__(self, path: Path, run: str, tick_rate: float, recorder: str = "inproc") -> None:

        import_mcap()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "fleet.recording.recorder",
                str(self.path),
                run,
                repr(float(tick_rate)),
                recorder,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        _widen_pipe(self._proc.stdin)
        self._batch: list = []
        self._puts = 0
        self._sent = time.monotonic()
        self._figures: dict | None = None
        self._lost = 0

    def put(self, topic: str, data: bytes, tick: int | None = None) -> None:
        self._batch.append((topic, data, tick, time.time_ns()))
        self._puts += 1
        if self._puts & 15 == 0 and (
            len(self._batch) >= 4096 or time.monotonic() - self._sent >= WRITE_EVERY
        ):
            self._send()  # (the clock read every 16 puts: a few ms at the runner's pace)

    def put_events(self, tick: int, row: list) -> None:
        """A tick's ``world/events``, as the ``events_row`` fields: the child encodes them (the
        same bytes as ``world.outbox.events_message``), so that the runner's core does not."""
        self.put("world/events", row, tick)

    def _send(self, last: dict | None = None) -> None:
        batch, self._batch = self._batch, []
        self._sent = time.monotonic()
        if self._proc.stdin is None or self._proc.stdin.closed:
            self._lost += len(batch)
            return
        try:
            if batch:
                self._proc.stdin.write(msgpack.packb(["put", batch], use_bin_type=True))
            if last is not None:
                self._proc.stdin.write(
                    msgpack.packb(
                        ["close", json_text(last["summary"]) if last["summary"] else None], use_bin_type=True
                    )
                )
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            self._lost += len(batch)
            log.warning(
                "recording: the recorder process is gone (%s); %d messages not recorded",
                self._proc.poll(),
                len(batch),
            )
            try:
                self._proc.stdin.close()
            except OSError:
                pass

    def close(self, summary: dict | None = None) -> dict:
        if self._figures is None:
            self._send({"summary": summary})
            try:
                out, err = self._proc.communicate(timeout=60)
                self._figures = json.loads(out.decode().strip().splitlines()[-1])
            except Exception as e:  # a recorder that failed: the run still ends well
                self._proc.kill()
                self._figures = {
                    "path": str(self.path),
                    "messages": 0,
                    "bytes": 0,
                    "rejected": 0,
                    "dropped": 0,
                    "error": f"the recorder process failed: {type(e).__name__}",
                }
            self._figures["dropped"] = int(self._figures.get("dropped", 0)) + self._lost
        return self._figures

    def figures(self) -> dict:
        return self._figures or {"path": str(self.path)}


def events_from_row(row: list) -> bytes:
    """The ``events`` message of an in-process tick from its fields ``[t, dec, col, ent, left,
    mv, step, rw, obs, alive, colo, blk, stk, dl, dlk]`` (``fleet.world.outbox.events_row``, by
    ``RecorderProcess.put_events``): the bytes a Zenoh world's ``events_message`` gives for them,
    with no late, missed, rejected or stale action."""
    t, dec, col, ent, left, mv, step, rw, obs, alive, colo, *jams = row
    blk, stk, dl, dlk = jams or ([], [], 0, [])
    return encode(
        "events",
        t=t,
        dec=dec,
        col=col,
        colo=colo,
        ent=ent,
        left=left,
        mv=mv,
        step=step,
        rw=rw,
        late=0,
        miss=0,
        rej=0,
        obs=obs,
        alive=alive,
        stale=0,
        **jam_fields(blk, stk, dl, dlk),
    )


def _recorder_main(argv: list[str]) -> int:
    """The recorder process: msgpack batches on stdin, written with a Recorder; its figures on
    stdout at ``close`` (or at the end of its input: the runner is gone)."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run's Ctrl-C is the runner's to handle
    path, run, tick_rate, recorder = argv
    rec = Recorder(Path(path), run, float(tick_rate), recorder=recorder)
    summary = None
    unpacker = msgpack.Unpacker(sys.stdin.buffer, raw=False, max_buffer_size=1 << 30)
    for what, arg in unpacker:
        if what == "put":
            for topic, data, tick, _ in arg:
                rec.put(topic, data if isinstance(data, bytes) else events_from_row(data), tick)
        else:
            summary = json.loads(arg) if arg else None
            break
    sys.stdout.write(json_text(rec.close(summary)) + "\n")
    return 0


# ---------------------------------------------------------------------------------------- reading


if __name__ == "__main__":
    import sys

    raise SystemExit(_recorder_main(sys.argv[1:]))
