"""Recordings: a run's messages in an MCAP file (``<out>/run.mcap``; docs/formats.md).

Writing: ``Recorder`` takes the fleet's messages as they arrive (``put(topic, data)``, cheap
enough for a Zenoh callback) and a thread of its own checks and writes them: one MCAP channel
per key (``world/snapshot``, ``world/events``, ``agent/3/report``, ...), the message bytes
unchanged (msgpack, a well-known MCAP message encoding), stamped with simulated time (a
message of tick t is logged at t / tick_rate seconds; ``sequence`` holds t), zstd chunks of
``CHUNK`` bytes with their indexes, so that a reader seeking to a time reads only the chunks
around it.

Reading: ``open_recording`` reads a run directory's recording (its segments: ``run.mcap``,
then ``run-2.mcap``, ... after a monitor restart) once, keeps the small kinds (events, reports,
commands) and an index of the large ones (snapshots, checkpoints), which it reads on demand by
time. A file cut short by a crash replays up to its last complete chunk, with a warning; a file
that is not MCAP, or not a fleet recording, is a RecordingError (one line, exit 2).

mcap is an optional extra (``fleet[record]``), imported only here and only when used.
"""

from __future__ import annotations

import bisect
import json
import logging
import threading
from array import array
from pathlib import Path

import msgpack

from fleet.wire.errors import ConfigError, ProtocolError
from fleet.wire.learner_config import n_states_of
from fleet.wire.messages import SCHEMA_VERSION, decode

log = logging.getLogger("fleet.recording")

FILE = "run.mcap"
PROFILE = "fleet"
#: The layout of a recording (topics, times, metadata); each message carries its own schema version.
FORMAT = 1
CHUNK = 512 * 1024
MAGIC = b"\x89MCAP0\r\n"
#: The kinds a recording holds, by the last part of their topic.
KINDS = {"world/config": "config", "world/snapshot": "snapshot", "world/events": "events", "world/cmdlog": "cmdlog",
         "world/done": "done", "report": "report", "checkpoint": "checkpoint"}
#: Messages a recorder holds before it drops (and counts) the next: its writer fell behind.
QUEUE = 100_000
#: The most channels (topics) one recording opens: MCAP numbers them in 16 bits, and a run has
#: a few per agent. Messages on a topic past it are refused and counted (a flood of made-up
#: agent ids cannot break the file).
MAX_CHANNELS = 16_384
#: Seconds between the writer's passes over what arrived.
WRITE_EVERY = 0.05


class RecordingError(ConfigError):
    """A file that cannot be replayed: not MCAP, not a fleet recording, or unreadable."""


def _mcap():
    try:
        import mcap.reader  # lazy: an optional extra
        import mcap.writer  # noqa: F401 (lazy: an optional extra)
    except ImportError:
        raise ConfigError("recordings need the record extra: pip install 'fleet[record]'") from None
    return mcap


def check_available() -> None:
    """ConfigError (one line) unless the record extra is installed."""
    _mcap()


def kind_of(topic: str) -> str | None:
    """The message kind of a recording's topic (None: not one a recording holds)."""
    if topic in KINDS:
        return KINDS[topic]
    parts = topic.split("/")
    if len(parts) == 3 and parts[0] == "agent" and parts[1].isdigit() and parts[2] in ("report", "checkpoint"):
        return parts[2]
    return None


def tick_of(kind: str, m: dict) -> int:
    """The tick a message belongs to (its time in the recording)."""
    if kind == "snapshot":
        return int(m["tick"])
    return int(m.get("t", 0) or 0)


def segments(run_dir: Path) -> list[Path]:
    """A run directory's recording files, in order: run.mcap, run-2.mcap, run-3.mcap, ..."""
    run_dir = Path(run_dir)
    found = [run_dir / FILE] if (run_dir / FILE).exists() else []
    more = sorted((p for p in run_dir.glob("run-*.mcap") if p.stem[4:].isdigit()), key=lambda p: int(p.stem[4:]))
    return found + more


def next_segment(run_dir: Path) -> Path:
    """Where a new recording of this run directory goes (a restarted monitor starts a new segment)."""
    have = segments(run_dir)
    return Path(run_dir) / (FILE if not have else f"run-{len(have) + 1}.mcap")


# ---------------------------------------------------------------------------------------- writing


def _lenient(kind: str, data: bytes, version: int) -> dict:
    """Decode a message of a recording written by schema ``version``: as is when it is this
    fleet's, else checked as this schema's (the fields both know)."""
    if version == SCHEMA_VERSION:
        return decode(kind, data)
    m = msgpack.unpackb(data, raw=False, strict_map_key=False)
    if not isinstance(m, dict):
        raise ProtocolError(f"{kind}: not a map")
    m["v"], m["k"] = SCHEMA_VERSION, kind
    return decode(kind, msgpack.packb(m, use_bin_type=True))


class _Segment:
    """One recording file: complete (indexed: large messages read on demand) or cut short."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.complete = False
        self._f = None
        self._reader = None

    def open(self):
        _mcap()
        from mcap.reader import SeekingReader  # lazy: an optional extra

        self._f = open(self.path, "rb")
        if self._f.read(8) != MAGIC:
            self._f.close()
            raise RecordingError(f"{self.path} is not an MCAP file")
        self._f.seek(0)
        self._reader = SeekingReader(self._f)
        try:
            summary = self._reader.get_summary()
            self.complete = summary is not None and len(summary.chunk_indexes) > 0
        except Exception:  # a file cut short: no summary section
            self.complete = False
        return self

    def header_and_records(self):
        """(header profile, metadata {name: dict}, iterator of (topic, log_time, sequence,
        publish_time, data), error or None once exhausted) read front to back, stopping at the
        first record that cannot be read (a file cut short)."""
        from mcap.records import Channel, Chunk, Header, Message, Metadata  # lazy: an optional extra
        from mcap.stream_reader import StreamReader, breakup_chunk  # lazy: an optional extra

        self._f.seek(0)
        stream = StreamReader(self._f, record_size_limit=1 << 30)
        state = {"profile": None, "meta": {}, "error": None}
        channels: dict[int, str] = {}

        def records():
            it = stream.records
            while True:
                try:
                    rec = next(it)
                except StopIteration:
                    return
                except Exception as e:  # truncated or corrupt from here on
                    state["error"] = f"{type(e).__name__}: {e}"
                    return
                if isinstance(rec, Header):
                    state["profile"] = rec.profile
                elif isinstance(rec, Metadata):
                    state["meta"][rec.name] = dict(rec.metadata)
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Chunk):
                    try:
                        inner = breakup_chunk(rec)
                    except Exception as e:  # a corrupt chunk ends the readable part
                        state["error"] = f"{type(e).__name__}: {e}"
                        return
                    for r in inner:
                        if isinstance(r, Channel):
                            channels[r.id] = r.topic
                        elif isinstance(r, Message) and r.channel_id in channels:
                            yield channels[r.channel_id], r.log_time, r.sequence, r.publish_time, r.data
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    yield channels[rec.channel_id], rec.log_time, rec.sequence, rec.publish_time, rec.data

        return state, records()

    def fetch(self, topic: str, start_ns: int, end_ns: int) -> list[tuple[int, bytes]]:
        """(log_time, data) of ``topic``'s messages in [start_ns, end_ns], read from the chunks
        that hold that time only (a complete segment)."""
        out = []
        for _, _, msg in self._reader.iter_messages(topics=[topic], starting_at=start_ns, ending_at=end_ns):
            out.append((msg.log_time, msg.data))
        return out

    def close(self) -> None:
        if self._f is not None:
            self._f.close()


class Recording:
    """What a run's recording holds, as of any tick (read by ``open_recording``)."""

    def __init__(self) -> None:
        self.paths: list[Path] = []
        self.warnings: list[str] = []
        self.meta: dict = {}
        self.config: dict | None = None
        self.summary: dict | None = None
        self.done: dict | None = None
        self.tick_rate = 125.0
        self.schema = SCHEMA_VERSION
        self.rejected = 0
        # per tick with events: the running totals (prefix sums) the status and charts show
        self.ticks = array("q")
        self.cum = {k: array("d") for k in ("collisions", "leaves", "distance")}
        self.last = {k: array("q") for k in ("late", "miss", "alive", "obs", "rej")}
        self.wall = array("d")           # when the recorder got each tick's events (s, wall clock)
        self.snapshot_ticks: list[int] = []
        self._snap_where: dict[int, tuple] = {}  # tick -> (segment, log_time) or (None, bytes)
        self.reports: dict[int, list] = {}       # agent -> [(tick, report)], in tick order
        self.checkpoints: dict[int, list] = {}   # agent -> [(tick, where)]
        self.commands: list[tuple[int, dict]] = []
        self._segments: list[_Segment] = []
        self._cache: dict[int, dict] = {}
        self._io = threading.Lock()  # one reader of the files at a time (pages' frames and Q-tables)

    # ------------------------------------------------------------------ what it spans
    @property
    def first_tick(self) -> int:
        return self.snapshot_ticks[0] if self.snapshot_ticks else 0

    @property
    def last_tick(self) -> int:
        ends = [self.snapshot_ticks[-1] if self.snapshot_ticks else 0, self.ticks[-1] + 1 if self.ticks else 0]
        return max(ends)

    @property
    def duration(self) -> float:
        return self.last_tick / self.tick_rate

    @property
    def approach(self) -> str:
        return (self.config or {}).get("learner", {}).get("approach", "angle-distance")

    @property
    def n_states(self) -> int:

        return n_states_of((self.config or {}).get("learner", {}))

    # ------------------------------------------------------------------ as of a tick
    def snapshot_at(self, tick: int) -> dict | None:
        """The last snapshot at or before ``tick`` (the first one before the first)."""
        if not self.snapshot_ticks:
            return None
        i = max(0, bisect.bisect_right(self.snapshot_ticks, tick) - 1)
        got = self.snapshots(self.snapshot_ticks[max(0, i - 8)], self.snapshot_ticks[i])
        return got[-1][1] if got else None  # (an invalid one: the valid one before it)

    def snapshots(self, lo: int, hi: int) -> list[tuple[int, dict]]:
        """Every snapshot of ticks lo..hi, decoded, in order (read from the file as needed)."""
        with self._io:
            return self._snapshots(lo, hi)

    def _snapshots(self, lo: int, hi: int) -> list[tuple[int, dict]]:
        a, b = bisect.bisect_left(self.snapshot_ticks, lo), bisect.bisect_right(self.snapshot_ticks, hi)
        want = self.snapshot_ticks[a:b]
        missing = [t for t in want if t not in self._cache]
        by_seg: dict[int, list[int]] = {}
        for t in missing:
            seg, where = self._snap_where[t]
            if seg is None:
                try:
                    self._cache[t] = self._decode("snapshot", where)
                except ProtocolError:
                    self._cache[t] = None  # (counted once, skipped after)
                    self.rejected += 1
            else:
                by_seg.setdefault(seg, []).append(t)
        for seg, ts in by_seg.items():
            ns = {self._snap_where[t][1]: t for t in ts}
            for log_time, data in self._segments[seg].fetch("world/snapshot", min(ns), max(ns)):
                t = ns.get(log_time)
                if t is not None and t not in self._cache:
                    try:
                        self._cache[t] = self._decode("snapshot", data)
                    except ProtocolError:
                        self._cache[t] = None
                        self.rejected += 1
        if len(self._cache) > 4096:  # keep the neighbourhood of what is shown
            for t in sorted(self._cache, key=lambda t: abs(t - hi))[2048:]:
                del self._cache[t]
        return [(t, self._cache[t]) for t in want if self._cache.get(t) is not None]

    def totals_at(self, tick: int) -> dict:
        """The run's running totals once ``tick`` ticks are done (the events of ticks 0..tick-1:
        a tick's events carry the tick it started at)."""
        i = bisect.bisect_right(self.ticks, tick - 1) - 1
        if i < 0:
            return {"tick": tick, "collisions": 0, "leaves": 0, "distance": 0.0, "late": 0, "miss": 0, "alive": 0,
                    "obs": 0, "rej": 0}
        out = {"tick": tick, **{k: v[i] for k, v in self.cum.items()}, **{k: v[i] for k, v in self.last.items()}}
        out["collisions"], out["leaves"] = int(out["collisions"]), int(out["leaves"])
        return out

    def reports_at(self, tick: int) -> dict[int, dict]:
        """Each agent's last report at or before ``tick``."""
        out = {}
        for aid, rows in self.reports.items():
            i = bisect.bisect_right([t for t, _ in rows], tick) - 1
            if i >= 0:
                out[aid] = rows[i][1]
        return out

    def checkpoint_at(self, aid: int, tick: int) -> dict | None:
        """Agent ``aid``'s Q-table from its last checkpoint at or before ``tick`` (with its ``t``)."""
        rows = self.checkpoints.get(aid) or []
        i = bisect.bisect_right([t for t, _ in rows], tick) - 1
        if i < 0:
            return None
        t, (seg, where) = rows[i]
        if seg is None:
            return self._decode("checkpoint", where)
        with self._io:
            found = self._segments[seg].fetch(f"agent/{aid}/checkpoint", where, where)
        for log_time, data in found:
            if log_time == where:
                return self._decode("checkpoint", data)
        return None

    def chart(self, upto_tick: int) -> list[list[float]]:
        """One point per simulated second up to ``upto_tick``: [second, collisions, leaves,
        collisions per px, ticks per wall second, deadline misses], as the live charts."""
        out = []
        per = max(1, int(round(self.tick_rate)))
        prev_wall = None
        for end in range(per - 1, min(upto_tick - 1, self.ticks[-1] if self.ticks else -1) + 1, per):
            i = bisect.bisect_right(self.ticks, end) - 1
            if i < 0:
                continue
            col, dist = self.cum["collisions"][i], self.cum["distance"][i]
            w = self.wall[i]
            rate = per / (w - prev_wall) if prev_wall is not None and w > prev_wall else 0.0
            prev_wall = w
            out.append([round((end + 1) / self.tick_rate, 3), int(col), int(self.cum["leaves"][i]),
                        col / dist if dist > 0 else 0.0, round(rate, 1), int(self.last["late"][i])])
        return out

    def _decode(self, kind: str, data: bytes) -> dict:
        m = _lenient(kind, data, self.schema)
        if kind == "snapshot":  # what the page draws passes the live view's checks too
            from fleet.monitor.view import check_snapshot  # lazy: only when this feature is on

            try:
                check_snapshot(m)
            except (KeyError, TypeError, ValueError) as e:
                raise ProtocolError(f"snapshot: {e}") from None
        return m

    def close(self) -> None:
        for s in self._segments:
            s.close()


def open_recording(path: Path, say=None) -> Recording:
    """Read the recording of a run directory (or one .mcap file). RecordingError if there is
    none, or it is not a fleet recording; warnings (also passed to ``say``) for a file cut short
    or written by another schema."""
    path = Path(path)
    if path.is_dir():
        files = segments(path)
        if not files:
            raise RecordingError(f"{path} holds no recording ({FILE}): record a run with --record")
    elif path.exists():
        files = [path]
    else:
        raise RecordingError(f"no such run directory or recording: {path}")
    rec = Recording()
    rec.paths = files
    events: dict[int, tuple] = {}
    reports: dict[int, dict[int, dict]] = {}
    checkpoints: dict[int, dict[int, tuple]] = {}
    commands = []
    for n, file in enumerate(files):
        seg = _Segment(file).open()
        rec._segments.append(seg)
        state, records = seg.header_and_records()
        started = False
        last_ns = 0
        for topic, log_time, seq, pub, data in records:
            if not started:
                _check_fleet(file, state, rec)
                started = True
            last_ns = max(last_ns, log_time)
            kind = kind_of(topic)
            if kind is None:
                continue
            tick = seq  # (the writer puts the tick in ``sequence``)
            try:
                if kind == "snapshot":
                    rec._snap_where[tick] = (n, log_time) if seg.complete else (None, bytes(data))
                    continue
                if kind == "checkpoint":
                    aid = int(topic.split("/")[1])
                    checkpoints.setdefault(aid, {})[tick] = (n, log_time) if seg.complete else (None, bytes(data))
                    continue
                m = rec._decode(kind, data)
            except (ProtocolError, ValueError, TypeError, KeyError):
                rec.rejected += 1
                continue
            if kind == "events":
                events[int(m["t"])] = (m, pub / 1e9)  # a tick replayed after a restart: the later one
            elif kind == "report":
                reports.setdefault(int(topic.split("/")[1]), {})[int(m["t"])] = m
            elif kind == "cmdlog":
                commands.append((int(m["t"]), {"cmd": m["cmd"], "reply": m["reply"]}))
            elif kind == "config":
                rec.config = m
            elif kind == "done":
                rec.done = m
        if not started:
            _check_fleet(file, state, rec)
        if state["error"] is not None or not seg.complete:
            msg = (f"{file.name} ends early (cut short by a crash or a kill?) after {last_ns / 1e9:.1f} simulated "
                   f"seconds: replaying up to its last complete chunk")
            rec.warnings.append(msg)
        if "summary" in state["meta"]:
            try:
                rec.summary = json.loads(state["meta"]["summary"].get("json", "null"))
            except ValueError:
                rec.rejected += 1
    if not events and not rec._snap_where:
        raise RecordingError(f"{path}: the recording holds no tick of the run")
    for t in sorted(events):
        m, wall = events[t]
        prev = len(rec.ticks) - 1
        rec.ticks.append(t)
        for k, v in (("collisions", len(m["col"])), ("leaves", len(m["left"])),
                     ("distance", float(m["step"]) * len(m["mv"]))):
            rec.cum[k].append((rec.cum[k][prev] if prev >= 0 else 0.0) + v)
        for k in rec.last:
            rec.last[k].append(int(m.get(k, 0) or 0))
        rec.wall.append(wall)
    rec.snapshot_ticks = sorted(rec._snap_where)
    rec.reports = {a: sorted(r.items()) for a, r in reports.items()}
    rec.checkpoints = {a: sorted(c.items()) for a, c in checkpoints.items()}
    rec.commands = sorted(commands, key=lambda c: c[0])
    for w in rec.warnings:
        log.warning("%s", w)
        if say is not None:
            say(f"warning: {w}")
    return rec


def _check_fleet(file: Path, state: dict, rec: Recording) -> None:
    """A fleet recording: MCAP profile ``fleet`` and its ``fleet`` metadata first."""
    if state["profile"] != PROFILE or "fleet" not in state["meta"]:
        raise RecordingError(f"{file} is an MCAP file but not a fleet recording (profile {state['profile']!r})")
    meta = state["meta"]["fleet"]
    try:
        rec.tick_rate = float(meta.get("tick_rate", "125"))
        rec.schema = int(meta.get("schema", SCHEMA_VERSION))
    except ValueError:
        raise RecordingError(f"{file}: its fleet metadata is unreadable") from None
    if not rec.meta:
        rec.meta = meta
        if rec.schema != SCHEMA_VERSION:
            rec.warnings.append(f"{file.name} was written by message schema {rec.schema} (this fleet reads "
                                f"{SCHEMA_VERSION}): fields this schema lacks are skipped")
