"""One recording file read within bounds: the MCAP layer under ``fleet.recording``.

A chunk is read only if it is one the writer could have written (zstd or none, at most
MAX_CHUNK_BYTES stored and decompressed, as its header and its zstd frame both say), both in
the front-to-back pass and where the file's index points, so that a small hostile file (a zstd
bomb) is refused in one line instead of expanding in memory.
"""

from __future__ import annotations

import struct
from pathlib import Path

import msgpack

from fleet.wire.errors import ConfigError, ProtocolError

__all__ = [
    "MAGIC",
    "MAX_CHUNK_BYTES",
    "RecordingError",
    "Segment",
    "check_chunk",
    "check_snapshot_counts",
    "chunk_records",
    "import_mcap",
]

MAGIC = b"\x89MCAP0\r\n"
#: A chunk's size, compressed or not (the writer's are 512 KiB, plus one message past it).
MAX_CHUNK_BYTES = 64 << 20


class RecordingError(ConfigError):
    """A file that cannot be replayed: not MCAP, not a fleet recording, or unreadable."""


def import_mcap():
    """The ``mcap`` package with its reader and writer imported (the record extra), or a
    ConfigError (one line) that says how to install it. Every use of mcap in fleet.recording
    starts here, so that a missing extra is that one line, never an ImportError."""
    try:
        import mcap.reader  # lazy: an optional extra
        import mcap.writer  # noqa: F401 (lazy: an optional extra)
    except ImportError:
        raise ConfigError("recordings need the record extra: pip install 'fleet[record]'") from None
    return mcap


def check_chunk(path: Path, compression: str, size: int, length: int, head: bytes) -> None:
    """RecordingError unless a chunk is one the reader takes: zstd or none (what the writer
    writes), at most MAX_CHUNK_BYTES both as stored and decompressed, as its header and its zstd
    frame say (zstandard allocates what the frame says, whatever the header)."""
    if compression not in ("", "zstd"):
        raise RecordingError(f"{path}: a chunk compressed with {compression[:16]!r} (fleet writes zstd)")
    if size > MAX_CHUNK_BYTES or length > MAX_CHUNK_BYTES:
        raise RecordingError(
            f"{path}: a chunk of {max(size, length):,} bytes, over the {MAX_CHUNK_BYTES:,} "
            "a recording's chunks may hold"
        )
    if compression == "zstd":
        import zstandard  # lazy: an optional extra (mcap's)

        try:
            frame = zstandard.frame_content_size(head)
        except zstandard.ZstdError:
            raise RecordingError(f"{path}: a chunk that is not zstd data") from None
        if frame > size:
            raise RecordingError(
                f"{path}: a chunk whose zstd frame holds {frame:,} bytes, more than the {size:,} it declares"
            )


_OPCODE_CHANNEL, _OPCODE_MESSAGE = 0x04, 0x05


def chunk_records(chunk) -> list[tuple]:
    """A checked chunk's channels and messages, in order: (id, topic, None, None, None, None)
    for a channel, (channel id, None, sequence, log time, publish time, data) for a message;
    other records are skipped. The records are read with ``struct`` from the decompressed bytes
    (mcap's own reader builds an object per record: refusing the 2,000,000-message hostile file
    took 16.6-21 s a `fleet replay` process through it, 7.1 s in process through this).
    ValueError (or struct.error) where the bytes do not hold whole records."""
    if chunk.compression == "zstd":
        import zstandard  # lazy: an optional extra (mcap's)

        raw = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    else:
        raw = chunk.data
    view, n, at, out = memoryview(raw), len(raw), 0, []
    head, msg, u16, u32 = (
        struct.Struct("<BQ"),
        struct.Struct("<HIQQ"),
        struct.Struct("<H"),
        struct.Struct("<I"),
    )
    while at < n:
        op, length = head.unpack_from(raw, at)
        at += 9
        end = at + length
        if end > n:
            raise ValueError("a record runs past its chunk")
        if op == _OPCODE_MESSAGE:
            if length < 22:
                raise ValueError("a message record too short")
            cid, seq, log_time, pub = msg.unpack_from(raw, at)
            out.append((cid, None, seq, log_time, pub, bytes(view[at + 22 : end])))
        elif op == _OPCODE_CHANNEL:
            (cid,) = u16.unpack_from(raw, at)
            (size,) = u32.unpack_from(raw, at + 4)
            if at + 8 + size > end:
                raise ValueError("a channel record's topic runs past it")
            out.append((cid, str(view[at + 8 : at + 8 + size], "utf-8"), None, None, None, None))
        at = end
    return out


class Segment:
    """One recording file: complete (indexed: large messages read on demand) or cut short."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.complete = False
        self._f = None
        self._reader = None

    def open(self):
        import_mcap()
        from mcap.reader import SeekingReader  # lazy: an optional extra

        self._f = open(self.path, "rb")
        if self._f.read(8) != MAGIC:
            self._f.close()
            raise RecordingError(f"{self.path} is not an MCAP file")
        self._f.seek(0)
        self._reader = SeekingReader(self._f, record_size_limit=MAX_CHUNK_BYTES + 4096)
        try:
            summary = self._reader.get_summary()
            self.complete = summary is not None and len(summary.chunk_indexes) > 0
        except Exception:  # a file cut short: no summary section
            self.complete = False
        if self.complete:  # the chunks the index points at, as the seeking reader will read them
            for ci in summary.chunk_indexes:
                self._check_chunk_at(ci.chunk_start_offset)
        return self

    def _check_chunk_at(self, offset: int) -> None:
        """The chunk record at ``offset`` within the reader's bounds (read from its header)."""
        f = self._f
        f.seek(offset)
        head = f.read(9 + 28 + 4)
        if len(head) < 41 or head[0] != 0x06:
            raise RecordingError(f"{self.path}: its index points at no chunk (offset {offset})")
        (size,) = struct.unpack_from("<Q", head, 25)
        (n,) = struct.unpack_from("<I", head, 37)
        compression = f.read(min(n, 16)).decode("utf-8", "replace")
        (length,) = struct.unpack("<Q", f.read(8).rjust(8, b"\0"))
        check_chunk(self.path, compression, size, length, f.read(32))
        f.seek(0)

    def header_and_records(self):
        """(header profile, metadata {name: dict}, iterator of (topic, log_time, sequence,
        publish_time, data), error or None once exhausted) read front to back, stopping at the
        first record that cannot be read (a file cut short)."""
        from mcap.records import Channel, Chunk, Header, Message, Metadata  # lazy: an optional extra
        from mcap.stream_reader import StreamReader  # lazy: an optional extra

        self._f.seek(0)
        # (chunks emitted whole, so that each is checked before it is decompressed)
        stream = StreamReader(self._f, emit_chunks=True, record_size_limit=MAX_CHUNK_BYTES + 4096)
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
                    check_chunk(
                        self.path, rec.compression, rec.uncompressed_size, len(rec.data), rec.data[:32]
                    )
                    try:
                        inner = chunk_records(rec)
                    except Exception as e:  # a corrupt chunk ends the readable part
                        state["error"] = f"{type(e).__name__}: {e}"
                        return
                    for cid, topic, seq, log_time, pub, data in inner:
                        if topic is not None:
                            channels[cid] = topic
                        elif cid in channels:
                            yield channels[cid], log_time, seq, pub, data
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


def check_snapshot_counts(data: bytes, max_agents: int, max_obstacles: int) -> None:
    """ProtocolError if a snapshot's lists of agents or obstacles are longer than a world's,
    read from the msgpack headers (nothing decoded: a forged million agents costs no memory)."""
    u = msgpack.Unpacker(max_buffer_size=len(data) + 1)
    u.feed(data)
    try:
        for _ in range(u.read_map_header()):
            key = u.unpack()
            if key not in ("agents", "obstacles"):
                u.skip()
                continue
            most = max_agents if key == "agents" else max_obstacles
            for _ in range(u.read_map_header()):
                u.skip()  # (the list's name)
                n = u.read_array_header()
                if n > most:
                    raise ProtocolError(f"snapshot: {n:,} {key}, more than a world holds ({most:,})")
                for _ in range(n):
                    u.skip()
    except (ValueError, msgpack.UnpackException, msgpack.ExtraData) as e:
        raise ProtocolError(f"snapshot: {type(e).__name__}") from None
