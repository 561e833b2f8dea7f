"""Hostile recordings, built record by record (mcap's own record classes), for the reader's
bounds: a zstd bomb, millions of tiny messages, a snapshot of a million agents, ticks and tick
rates no run has. Each is a small file; ``python tests/recording/hostile.py DIR`` writes them all."""

from __future__ import annotations

import sys
from pathlib import Path

import msgpack
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Chunk, Header, Message, Metadata

from fleet.recording import PROFILE
from fleet.wire.messages import SCHEMA_VERSION, encode

MAGIC = b"\x89MCAP0\r\n"


def _record(rec) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return b.end()


def _message(channel: int, tick: int, data: bytes) -> bytes:
    return _record(
        Message(channel_id=channel, log_time=tick * 8_000_000, data=data, publish_time=0, sequence=tick)
    )


def _chunk(
    inner: bytes, compression: str = "zstd", declared: int | None = None, content_size: bool = True
) -> bytes:
    data = zstandard.ZstdCompressor(write_content_size=content_size).compress(inner) if compression else inner
    return _record(
        Chunk(
            compression=compression,
            data=data,
            message_start_time=0,
            message_end_time=0,
            uncompressed_crc=0,
            uncompressed_size=len(inner) if declared is None else declared,
        )
    )


def write(path: Path, body: list[bytes], tick_rate: str = "125") -> Path:
    """An MCAP file of a fleet recording's header and metadata, then ``body`` (records), with no
    summary (a file cut short, as a crash leaves: the reader reads it front to back)."""
    head = [
        MAGIC,
        _record(Header(profile=PROFILE, library="hostile")),
        _record(
            Metadata(
                name="fleet",
                metadata={
                    "tick_rate": tick_rate,
                    "schema": str(SCHEMA_VERSION),
                    "format": "1",
                    "run": "hostile",
                },
            )
        ),
    ]
    path.write_bytes(b"".join(head + body))
    return path


def channel(cid: int, topic: str) -> bytes:
    return _record(Channel(id=cid, topic=topic, message_encoding="msgpack", metadata={}, schema_id=0))


def events(t: int) -> bytes:
    return encode(
        "events",
        t=t,
        dec=[],
        col=[],
        ent=[],
        left=[],
        mv=[],
        step=1.0,
        rw=[],
        late=0,
        miss=0,
        rej=0,
        obs=0,
        alive=0,
    )


def config(duration: float = 60.0) -> bytes:
    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.world_config import WorldConfig

    return encode(
        "config",
        world=WorldConfig().to_dict(),
        learner=LearnerConfig().to_dict(),
        clock="lockstep",
        run="hostile",
        duration=duration,
        checkpoint_every=1250,
    )


def snapshot(tick: int, n: int = 2) -> bytes:
    return msgpack.packb(
        {
            "obstacles": {"id": [0], "xy": [[50.0, 50.0]], "r": [5.0], "border": [False]},
            "tick": tick,
            "size": [1184, 761],
            "agents": {
                "id": list(range(n)),
                "colour": ["#123456"] * n,
                "xy": [[100.0, 100.0]] * n,
                "heading": [0.0] * n,
                "waiting": [False] * n,
                "colliding": [False] * n,
                "action": [0] * n,
                "reward": [0.0] * n,
                "misses": [0] * n,
            },
            "paused": False,
            "v": SCHEMA_VERSION,
            "k": "snapshot",
        }
    )


def sane_start() -> list[bytes]:
    """A config, ten ticks of events and a snapshot: a recording that replays."""
    inner = (
        channel(1, "world/config")
        + _message(1, 0, config())
        + channel(2, "world/events")
        + b"".join(_message(2, t, events(t)) for t in range(10))
        + channel(4, "world/snapshot")
        + _message(4, 0, snapshot(0))
    )
    return [_chunk(inner)]


def zstd_bomb(path: Path) -> Path:
    """A chunk of 4 KB that declares 4 GiB and whose zstd frame holds 200 MB."""
    return write(path, sane_start() + [_chunk(b"\0" * (200 << 20), declared=4 << 30)])


def quiet_bomb(path: Path) -> Path:
    """A chunk that declares 1 KB while its zstd frame holds 200 MB."""
    return write(path, sane_start() + [_chunk(b"\0" * (200 << 20), declared=1024)])


def tiny_messages(path: Path, n: int = 12_000_000) -> Path:
    """``n`` tiny messages on a report key, in chunks of 100,000 (a few hundred KB of file)."""
    one = _message(3, 5, b"\x00")
    body = sane_start() + [_chunk(channel(3, "agent/1/report"))]
    per = 100_000
    block = _chunk(one * per)
    body += [block] * (n // per)
    return write(path, body)


def million_agents(path: Path, n: int = 1_000_000) -> Path:
    """A snapshot of ``n`` agents."""
    agents = {
        "id": list(range(n)),
        "colour": ["#123456"] * n,
        "xy": [[1.0, 1.0]] * n,
        "heading": [0.0] * n,
        "waiting": [False] * n,
        "colliding": [False] * n,
        "action": [0] * n,
        "reward": [0.0] * n,
        "misses": [0] * n,
    }
    snap = msgpack.packb(
        {
            "obstacles": {"id": [], "xy": [], "r": [], "border": []},
            "tick": 5,
            "size": [1184, 761],
            "agents": agents,
            "paused": False,
            "v": SCHEMA_VERSION,
            "k": "snapshot",
        }
    )
    inner = channel(4, "world/snapshot") + _message(4, 5, snap)
    return write(path, sane_start() + [_chunk(inner)])


def many_agents(path: Path) -> Path:
    """A snapshot of 200,000 agents: within the bytes of the largest world's, past its agents."""
    return million_agents(path, 200_000)


def far_tick(path: Path) -> Path:
    """One events message at tick 2^62 - 1 in a run's recording."""
    return write(path, sane_start() + [_chunk(_message(2, 11, events(2**62 - 1)))])


def only_far_ticks(path: Path) -> Path:
    """A config, then events at tick 2^62 - 1 only."""
    inner = channel(1, "world/config") + _message(1, 0, config()) + channel(2, "world/events")
    return write(path, [_chunk(inner + _message(2, 11, events(2**62 - 1)))])


def far_snapshot(path: Path) -> Path:
    """A snapshot at sequence 2^32 - 1 in a recording of a 60 s run."""
    return write(path, sane_start() + [_chunk(_message(4, 2**32 - 1, snapshot(2**32 - 1)))])


def tick_rate(path: Path, rate: str) -> Path:
    return write(path, sane_start(), tick_rate=rate)


#: name -> (builder(path), the words of the one line the file is refused with); every file
#: is refused whole but those of SKIPPED
HOSTILE = {
    "zstd-bomb": (zstd_bomb, "bytes, over the"),
    "quiet-bomb": (quiet_bomb, "zstd frame holds"),
    "tiny-messages": (tiny_messages, "more than 1,000,000 messages"),
    "million-agents": (million_agents, "of the largest world"),
    "many-agents": (many_agents, "more than a world holds"),
    "only-far-ticks": (only_far_ticks, "holds no tick"),
    "tick-rate-0": (lambda p: tick_rate(p, "0"), "tick rate of 0"),
    "tick-rate-tiny": (lambda p: tick_rate(p, "1e-300"), "tick rate of 1e-300"),
    "tick-rate-nan": (lambda p: tick_rate(p, "nan"), "tick rate of nan"),
}
#: A run's recording with one forged message in it (the recorder took it): the message is
#: skipped with a warning of these words, the run replays.
SKIPPED = {
    "far-tick": (far_tick, "were skipped"),
    "far-snapshot": (far_snapshot, "past the run's end (tick 7,625) were skipped"),
}


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, (build, _) in HOSTILE.items():
        p = build(out / f"{name}.mcap")
        print(f"{p}: {p.stat().st_size:,} bytes")
