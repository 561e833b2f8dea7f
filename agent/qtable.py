"""The Q-table and its file format (docs/formats.md): a versioned msgpack map.

A table is a flat list of floats, ``q[s * N_ACTIONS + a]``, plus a visit count per state.
Files are written atomically (temporary file, fsync, rename), so a crash mid-write leaves
the previous checkpoint intact.
"""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import msgpack

from fleet.runtime import atomic_write
from fleet.wire.actions import ACTION_NAMES, N_ACTIONS
from fleet.wire.errors import QTableError

__all__ = [
    "FORMAT",
    "MAX_QTABLE_BYTES",
    "QTable",
    "VERSION",
]

# CPython's builtin SHA-256: the same digest as hashlib without loading OpenSSL (its cost:
# docs/performance.md)
try:
    from _sha256 import sha256
except ImportError:  # pragma: no cover - other interpreters, Python 3.12+ (_sha2)
    try:
        from _sha2 import sha256
    except ImportError:
        from hashlib import sha256

#: The largest Q-table file read (65,536 states: about 3 MB).
MAX_QTABLE_BYTES = 16 << 20
FORMAT = "fleet.qtable"
VERSION = 1


class QTable:
    """Q(s, a) for ``n_states`` states and the four actions, initialised to 0 (Alg. 4 l.1)."""

    __slots__ = ("n_states", "q", "visits")

    def __init__(self, n_states: int, q: list[float] | None = None, visits: list[int] | None = None) -> None:
        self.n_states = n_states
        self.q = [0.0] * (n_states * N_ACTIONS) if q is None else q
        self.visits = [0] * n_states if visits is None else visits

    def coverage(self) -> int:
        """States visited at least once."""
        return sum(1 for v in self.visits if v)  # portable: integers

    def digest(self) -> bytes:
        """SHA-256 of the table's exact values (little-endian doubles), for the run digest."""
        return sha256(struct.pack(f"<{len(self.q)}d", *self.q)).digest()

    # ------------------------------------------------------------------ files
    def to_bytes(self, approach: str, meta: dict | None = None) -> bytes:
        return msgpack.packb(
            {
                "format": FORMAT,
                "version": VERSION,
                "approach": approach,
                "states": self.n_states,
                "actions": list(ACTION_NAMES),
                "q": self.q,
                "visits": self.visits,
                "meta": meta or {},
            }
        )

    def save(self, path: str | os.PathLike, approach: str, meta: dict | None = None) -> None:
        """Write atomically (``fleet.runtime.atomic_write``): a crash leaves the last checkpoint."""
        atomic_write(path, self.to_bytes(approach, meta))

    @classmethod
    def from_bytes(
        cls, data: bytes, approach: str | None = None, n_states: int | None = None, where: str = "Q-table"
    ) -> tuple["QTable", dict]:
        """Parse and validate; QTableError says what is wrong. Returns (table, meta)."""
        try:
            m = msgpack.unpackb(data, raw=False, strict_map_key=False)
        except Exception as e:
            raise QTableError(f"{where}: not a fleet Q-table file ({type(e).__name__})") from None
        if not isinstance(m, dict) or m.get("format") != FORMAT:
            raise QTableError(
                f"{where}: not a fleet Q-table file (format "
                f"{m.get('format') if isinstance(m, dict) else None!r})"
            )
        if m.get("version") != VERSION:
            raise QTableError(
                f"{where}: unsupported Q-table version {m.get('version')!r} (this fleet reads {VERSION})"
            )
        if approach is not None and m.get("approach") != approach:
            raise QTableError(
                f"{where}: table is for approach {m.get('approach')!r}, learner uses {approach!r}"
            )
        ns = m.get("states")
        if not isinstance(ns, int) or ns <= 0 or (n_states is not None and ns != n_states):
            raise QTableError(f"{where}: table has {ns!r} states, learner needs {n_states}")
        q, visits = m.get("q"), m.get("visits")
        if (
            not isinstance(q, list)
            or len(q) != ns * N_ACTIONS
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in q
            )
        ):
            raise QTableError(f"{where}: q must be {ns * N_ACTIONS} finite numbers")
        if (
            not isinstance(visits, list)
            or len(visits) != ns
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in visits)
        ):
            raise QTableError(f"{where}: visits must be {ns} non-negative integers")
        meta = m.get("meta") if isinstance(m.get("meta"), dict) else {}
        return cls(ns, [float(v) for v in q], list(visits)), meta

    @classmethod
    def load(
        cls, path: str | os.PathLike, approach: str | None = None, n_states: int | None = None
    ) -> tuple["QTable", dict]:
        p = Path(path)
        try:
            if not p.is_file():  # (a FIFO would block, /dev/zero never end, a dangling link is no table)
                what = "a link to nothing" if p.is_symlink() and not p.exists() else "not a regular file"
                raise QTableError(f"cannot read Q-table {str(path)!r}: {what}")
            with open(p, "rb") as f:
                data = f.read(MAX_QTABLE_BYTES + 1)
        except OSError as e:
            raise QTableError(f"cannot read Q-table {str(path)!r}: {e.strerror}") from None
        if len(data) > MAX_QTABLE_BYTES:
            raise QTableError(f"cannot read Q-table {str(path)!r}: larger than {MAX_QTABLE_BYTES >> 20} MiB")
        return cls.from_bytes(data, approach, n_states, where=str(path))
