"""Recordings: a run's messages in an MCAP file (``<out>/run.mcap``; docs/formats.md), in a room
of their own: the file's format and its reader (this module), the MCAP layer read within bounds
(``fleet.recording.segment``), the writer (``fleet.recording.recorder``) and the playback the
dashboard shows (``fleet.recording.replay``). They stand on the contract alone (fleet.wire):
the monitor process and the runners record through them, `fleet replay` and `fleet video` read
them (fleet.run.replay).

Writing: ``Recorder`` (fleet.recording.recorder) takes the fleet's messages as they arrive
(``put(topic, data)``, cheap enough for a Zenoh callback) and a thread of its own checks and
writes them: one MCAP channel per key (``world/snapshot``, ``world/events``, ``agent/3/report``,
...), the message bytes unchanged (msgpack, a well-known MCAP message encoding), stamped with
simulated time (a message of tick t is logged at t / tick_rate seconds; ``sequence`` holds t),
zstd chunks of ``CHUNK`` bytes with their indexes, so that a reader seeking to a time reads only
the chunks around it.

Reading: ``open_recording`` reads a run directory's recording (its segments: ``run.mcap``,
then ``run-2.mcap``, ... after a monitor restart) once, keeps the small kinds (events, reports,
commands) and an index of the large ones (snapshots, checkpoints), which it reads on demand by
time. A file cut short by a crash replays up to its last complete chunk, with a warning; a file
that is not MCAP, or not a fleet recording, is a RecordingError (one line, exit 2), and so is
one past the reader's bounds (``MAX_MESSAGES`` and the others below, ``MAX_CHUNK_BYTES`` in
fleet.recording.segment): a hostile file is refused within seconds, not read into memory or
time without end.

mcap is an optional extra (``fleet[record]``), imported only in this room and only when used.
"""

from __future__ import annotations

import bisect
import json
import logging
import threading
from array import array
from pathlib import Path

import msgpack

from fleet.recording.segment import RecordingError, Segment, check_snapshot_counts, import_mcap
from fleet.wire.drawable import check_snapshot
from fleet.wire.errors import ProtocolError
from fleet.wire.learner_config import n_states_of
from fleet.wire.messages import MAX_AGENTS, SCHEMA_VERSION, decode
from fleet.wire.world_config import MAX_OBSTACLES

__all__ = [
    "CHUNK",
    "FILE",
    "FORMAT",
    "KINDS",
    "MAX_CHANNELS",
    "MAX_KEPT_BYTES",
    "MAX_MESSAGES",
    "MAX_SNAPSHOT_BYTES",
    "MAX_TICK",
    "PROFILE",
    "QUEUE",
    "SUMS",
    "TICK_RATES",
    "WRITE_EVERY",
    "Recording",
    "RecordingError",
    "check_available",
    "kind_of",
    "next_segment",
    "open_recording",
    "segments",
    "tick_of",
]

log = logging.getLogger("fleet.recording")

FILE = "run.mcap"
PROFILE = "fleet"
#: The layout of a recording (topics, times, metadata); each message carries its own schema version.
FORMAT = 1
CHUNK = 512 * 1024
#: The kinds a recording holds, by the last part of their topic.
KINDS = {
    "world/config": "config",
    "world/snapshot": "snapshot",
    "world/events": "events",
    "world/cmdlog": "cmdlog",
    "world/done": "done",
    "report": "report",
    "checkpoint": "checkpoint",
}
#: Messages a recorder holds before it drops (and counts) the next: its writer fell behind.
QUEUE = 100_000
#: The most channels (topics) one recording opens: MCAP numbers them in 16 bits, and a run has
#: a few per agent. Messages on a topic past it are refused and counted (a flood of made-up
#: agent ids cannot break the file).
MAX_CHANNELS = 16_384
#: Seconds between the writer's passes over what arrived.
WRITE_EVERY = 0.05

# What a reader takes from a recording at most; past any of these it refuses the recording.
#: Messages in a recording (all its segments): 1.7 hours of 25 agents (about 160 a second),
#: 14 minutes of 1,000; refused past it in 3.7-6.4 s here (tests/recording/test_hostile_recordings.py).
MAX_MESSAGES = 1_000_000
#: One snapshot's bytes: the largest world's (MAX_AGENTS agents, MAX_OBSTACLES obstacles) is about 40 MB.
MAX_SNAPSHOT_BYTES = 48 << 20
#: The bytes of messages kept in memory (reports, and the large kinds of a file cut short).
MAX_KEPT_BYTES = 512 << 20
#: The last tick a message may name: the fastest tick rate for the longest run.
MAX_TICK = 10_000 * 31_536_000
#: Tick rates a recording may state (WorldConfig's).
TICK_RATES = (1.0, 10_000.0)
#: The running totals of the events a recording keeps per tick (``Recording.totals_at``): the
#: figures' counts (contacts: carts blocked; stuck_ticks: stuck carts; deadlocks: new ones).
SUMS = ("collisions", "leaves", "distance", "contacts", "stuck_ticks", "deadlocks")


def check_available() -> None:
    """ConfigError (one line) unless the record extra is installed."""
    import_mcap()


def kind_of(topic: str) -> str | None:
    """The message kind of a recording's topic (None: not one a recording holds)."""
    if topic in KINDS:
        return KINDS[topic]
    parts = topic.split("/")
    if (
        len(parts) == 3
        and parts[0] == "agent"
        and parts[1].isdigit()
        and parts[2] in ("report", "checkpoint")
    ):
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
    more = sorted(
        (p for p in run_dir.glob("run-*.mcap") if p.stem[4:].isdigit()), key=lambda p: int(p.stem[4:])
    )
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
        self.cum = {k: array("d") for k in SUMS}
        self.last = {k: array("q") for k in ("late", "miss", "alive", "obs", "rej")}
        self.wall = array("d")  # when the recorder got each tick's events (s, wall clock)
        self.snapshot_ticks: list[int] = []
        self._snap_where: dict[int, tuple] = {}  # tick -> (segment, log_time) or (None, bytes)
        self.reports: dict[int, list] = {}  # agent -> [(tick, report's bytes)], in tick order
        self._report_ticks: dict[int, list] = {}  # agent -> its reports' ticks
        self.checkpoints: dict[int, list] = {}  # agent -> [(tick, where)]
        self.commands: list[tuple[int, dict]] = []
        self._segments: list[Segment] = []
        self._cache: dict[int, dict] = {}
        self._io = threading.Lock()  # one reader of the files at a time (pages' frames and Q-tables)

    # ------------------------------------------------------------------ what it spans
    @property
    def first_tick(self) -> int:
        return self.snapshot_ticks[0] if self.snapshot_ticks else 0

    @property
    def last_tick(self) -> int:
        ends = [
            self.snapshot_ticks[-1] if self.snapshot_ticks else 0,
            self.ticks[-1] + 1 if self.ticks else 0,
        ]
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
            return {
                "tick": tick,
                "collisions": 0,
                "leaves": 0,
                "distance": 0.0,
                "contacts": 0,
                "stuck_seconds": 0.0,
                "deadlocks": 0,
                "late": 0,
                "miss": 0,
                "alive": 0,
                "obs": 0,
                "rej": 0,
            }
        out = {
            "tick": tick,
            **{k: v[i] for k, v in self.cum.items()},
            **{k: v[i] for k, v in self.last.items()},
        }
        for k in ("collisions", "leaves", "contacts", "deadlocks"):
            out[k] = int(out[k])
        out["stuck_seconds"] = round(out.pop("stuck_ticks") / self.tick_rate, 3)
        return out

    def reports_at(self, tick: int) -> dict[int, dict]:
        """Each agent's last report at or before ``tick``."""
        out = {}
        for aid, rows in self.reports.items():
            ticks = self._report_ticks.get(aid)
            if ticks is None:
                ticks = self._report_ticks[aid] = [t for t, _ in rows]
            i = bisect.bisect_right(ticks, tick) - 1
            if i >= 0:
                out[aid] = self._decode("report", rows[i][1])  # (checked when the file was read)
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
        collisions per px, ticks per wall second, deadline misses, contacts, stuck cart-seconds,
        deadlocks], as the live charts."""
        out = []
        per = max(1, int(round(self.tick_rate)))
        prev_wall = None
        ticks = self.ticks
        last = min(upto_tick - 1, ticks[-1] if ticks else -1)
        # one point per second that ends by ``last`` and holds events (the last of them): the
        # seconds the events span, not every second up to the last tick (a forged tick is far)
        for i in range(bisect.bisect_right(ticks, last)):
            end = ticks[i] // per * per + per - 1
            if end > last or (i + 1 < len(ticks) and ticks[i + 1] <= end):
                continue
            col, dist = self.cum["collisions"][i], self.cum["distance"][i]
            w = self.wall[i]
            rate = per / (w - prev_wall) if prev_wall is not None and w > prev_wall else 0.0
            prev_wall = w
            out.append(
                [
                    round((end + 1) / self.tick_rate, 3),
                    int(col),
                    int(self.cum["leaves"][i]),
                    col / dist if dist > 0 else 0.0,
                    round(rate, 1),
                    int(self.last["late"][i]),
                    int(self.cum["contacts"][i]),
                    round(self.cum["stuck_ticks"][i] / self.tick_rate, 3),
                    int(self.cum["deadlocks"][i]),
                ]
            )
        return out

    def _decode(self, kind: str, data: bytes) -> dict:
        if kind == "snapshot" and len(data) > 1 << 20:  # (a smaller one cannot hold too many)
            check_snapshot_counts(data, MAX_AGENTS, MAX_OBSTACLES)
        m = _lenient(kind, data, self.schema)
        if kind == "snapshot":  # what the page draws passes the live view's checks too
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
    none, it is not a fleet recording or it is past the reader's bounds; warnings (also passed
    to ``say``) for a file cut short or written by another schema."""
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
    ev = _Events()
    reports: dict[int, dict[int, bytes]] = {}
    checkpoints: dict[int, dict[int, tuple]] = {}
    commands = []
    count = kept = beyond = 0
    kinds: dict[str, str | None] = {}  # topic -> its kind (None: not one a recording holds)
    for n, file in enumerate(files):
        seg = Segment(file).open()
        rec._segments.append(seg)
        state, records = seg.header_and_records()
        started = False
        last_ns = 0
        for topic, log_time, seq, pub, data in records:
            if not started:
                _check_fleet(file, state, rec)
                started = True
            count += 1
            if count > MAX_MESSAGES:
                raise RecordingError(
                    f"{path}: more than {MAX_MESSAGES:,} messages, more than a recording "
                    "fleet replays may hold"
                )
            if log_time > last_ns:
                last_ns = log_time
            kind = kinds.get(topic, "?")
            if kind == "?":
                kind = kinds[topic] = kind_of(topic) if len(kinds) < 4 * MAX_CHANNELS else None
            if kind is None:
                continue
            tick = seq  # (the writer puts the tick in ``sequence``)
            if kind == "snapshot" and len(data) > 1 << 20:  # (a smaller one cannot hold too many)
                if len(data) > MAX_SNAPSHOT_BYTES:
                    raise RecordingError(
                        f"{file}: a snapshot of {len(data):,} bytes, over the "
                        f"{MAX_SNAPSHOT_BYTES:,} of the largest world"
                    )
                try:
                    check_snapshot_counts(data, MAX_AGENTS, MAX_OBSTACLES)
                except ProtocolError as e:
                    raise RecordingError(f"{file}: {e}") from None
            try:
                if kind in ("snapshot", "checkpoint"):
                    if seg.complete:
                        where = (n, log_time)
                    else:  # (a file cut short: no index to read it from later)
                        where = (None, bytes(data))
                        kept += len(data)
                    if kind == "snapshot":
                        rec._snap_where[tick] = where
                    else:
                        checkpoints.setdefault(int(topic.split("/")[1]), {})[tick] = where
                else:
                    m = rec._decode(kind, data)
                    t = int(m.get("t", 0) or 0)
                    if not 0 <= t <= MAX_TICK:
                        beyond += 1  # (no run gets there: a forgery the recorder took)
                        continue
                    if kind == "events":
                        ev.add(t, m, pub / 1e9)  # a tick replayed after a restart: the later one
                    elif kind == "report":
                        reports.setdefault(int(topic.split("/")[1]), {})[t] = bytes(data)
                        kept += len(data)
                    elif kind == "cmdlog":
                        commands.append((t, {"cmd": m["cmd"], "reply": m["reply"]}))
                        kept += len(data)
                    elif kind == "config":
                        rec.config = m
                    elif kind == "done":
                        rec.done = m
            except (ProtocolError, ValueError, TypeError, KeyError):
                rec.rejected += 1
                continue
            if kept > MAX_KEPT_BYTES:
                raise RecordingError(
                    f"{path}: more than {MAX_KEPT_BYTES >> 20} MiB of messages to keep, more "
                    "than a recording fleet replays may hold"
                )
        if not started:
            _check_fleet(file, state, rec)
        if state["error"] is not None or not seg.complete:
            msg = (
                f"{file.name} ends early (cut short by a crash or a kill?) after "
                f"{last_ns / 1e9:.1f} simulated "
                f"seconds: replaying up to its last complete chunk"
            )
            rec.warnings.append(msg)
        if "summary" in state["meta"]:
            try:
                rec.summary = json.loads(state["meta"]["summary"].get("json", "null"))
            except ValueError:
                rec.rejected += 1
    end = _run_end(rec)
    past = sum(t > end for t in ev.ticks) + sum(t > end for t in rec._snap_where)
    past += sum(t > end for r in reports.values() for t in r) + sum(
        t > end for c in checkpoints.values() for t in c
    )
    past += sum(t > end for t, _ in commands) + beyond
    if past:  # messages of ticks the run never reached: forgeries it recorded, skipped
        rec.rejected += past
        rec.warnings.append(
            f"{past:,} messages of ticks past the run's end (tick {end:,}) were skipped: not the run's"
        )
        rec._snap_where = {t: w for t, w in rec._snap_where.items() if t <= end}
    if not any(t <= end for t in ev.ticks) and not rec._snap_where:
        raise RecordingError(f"{path}: the recording holds no tick of the run")
    ev.into(rec, end)
    rec.snapshot_ticks = sorted(rec._snap_where)
    rec.reports = {a: sorted((t, b) for t, b in r.items() if t <= end) for a, r in reports.items()}
    rec.checkpoints = {a: sorted((t, w) for t, w in c.items() if t <= end) for a, c in checkpoints.items()}
    rec.commands = sorted((c for c in commands if c[0] <= end), key=lambda c: c[0])
    for w in rec.warnings:
        log.warning("%s", w)
        if say is not None:
            say(f"warning: {w}")
    return rec


class _Events:
    """A recording's events as read: the few figures of each tick, in flat arrays (a tick read
    twice, after a monitor's restart: the later one)."""

    def __init__(self) -> None:
        self.ticks = array("q")
        self.sums = {k: array("d") for k in SUMS}
        self.last = {k: array("q") for k in ("late", "miss", "alive", "obs", "rej")}
        self.wall = array("d")

    def add(self, t: int, m: dict, wall: float) -> None:
        self.ticks.append(t)
        self.sums["collisions"].append(len(m["col"]))
        self.sums["leaves"].append(len(m["left"]))
        self.sums["distance"].append(float(m["step"]) * len(m["mv"]))
        # (a recording made before them has none: no contact, no jam)
        self.sums["contacts"].append(len(m.get("blk", ())))
        self.sums["stuck_ticks"].append(len(m.get("stk", ())))
        self.sums["deadlocks"].append(m.get("dl", 0))
        for k, v in self.last.items():
            v.append(min(int(m.get(k, 0) or 0), 1 << 62))
        self.wall.append(wall)

    def into(self, rec: Recording, end: int) -> None:
        """The running totals by tick (each tick once, its last reading; none past ``end``)
        into ``rec``."""
        ticks = self.ticks
        order = range(len(ticks))
        if any(ticks[i] >= ticks[i + 1] for i in range(len(ticks) - 1)) or (ticks and ticks[-1] > end):
            latest = {t: i for i, t in enumerate(ticks) if t <= end}  # (a restart, or forgeries: rare)
            order = [latest[t] for t in sorted(latest)]
        total = dict.fromkeys(self.sums, 0.0)
        for i in order:
            rec.ticks.append(ticks[i])
            for k, v in self.sums.items():
                total[k] += v[i]
                rec.cum[k].append(total[k])
            for k, v in self.last.items():
                rec.last[k].append(v[i])
            rec.wall.append(self.wall[i])


def _run_end(rec: Recording) -> int:
    """The last tick a message of this run may name: its config's duration and a second more,
    or MAX_TICK for a run without one."""
    try:
        return min(MAX_TICK, int(float((rec.config or {})["duration"]) * rec.tick_rate + rec.tick_rate))
    except (KeyError, TypeError, ValueError, OverflowError):
        return MAX_TICK


def _check_fleet(file: Path, state: dict, rec: Recording) -> None:
    """A fleet recording: MCAP profile ``fleet`` and its ``fleet`` metadata first."""
    if state["profile"] != PROFILE or "fleet" not in state["meta"]:
        raise RecordingError(
            f"{file} is an MCAP file but not a fleet recording (profile {state['profile']!r})"
        )
    meta = state["meta"]["fleet"]
    try:
        rec.tick_rate = float(meta.get("tick_rate", "125"))
        rec.schema = int(meta.get("schema", SCHEMA_VERSION))
    except ValueError:
        raise RecordingError(f"{file}: its fleet metadata is unreadable") from None
    lo, hi = TICK_RATES
    if not lo <= rec.tick_rate <= hi:  # (NaN fails it too)
        raise RecordingError(
            f"{file}: a tick rate of {rec.tick_rate:g} a second (a run's is {lo:g} to {hi:g})"
        )
    if not rec.meta:
        rec.meta = meta
        if rec.schema != SCHEMA_VERSION:
            rec.warnings.append(
                f"{file.name} was written by message schema {rec.schema} (this fleet reads "
                f"{SCHEMA_VERSION}): fields this schema lacks are skipped"
            )
