"""The Q-table file: round trip, atomic save, and clear errors on bad files."""

import msgpack
import pytest

from fleet.agent.qtable import QTable
from fleet.wire.errors import QTableError


def test_round_trip(tmp_path):
    t = QTable(16)
    t.q[5] = 1.25
    t.q[63] = -3.5
    t.visits[3] = 7
    p = tmp_path / "a.qtable"
    t.save(p, "cardinal", {"agent": 3})
    back, meta = QTable.load(p, "cardinal", 16)
    assert back.q == t.q and back.visits == t.visits and meta == {"agent": 3}
    assert back.digest() == t.digest()
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed away


def test_digest_changes_with_any_value():
    a, b = QTable(500), QTable(500)
    assert a.digest() == b.digest()
    b.q[1999] = 1e-12
    assert a.digest() != b.digest()


@pytest.mark.parametrize(
    "data,msg",
    [
        (b"\x00\x01garbage", "not a fleet Q-table"),
        (msgpack.packb({"format": "other"}), "not a fleet Q-table"),
        (msgpack.packb({"format": "fleet.qtable", "version": 99}), "unsupported Q-table version"),
        (
            msgpack.packb(
                {"format": "fleet.qtable", "version": 1, "approach": "angle-distance", "states": 16}
            ),
            "approach",
        ),
        (
            msgpack.packb({"format": "fleet.qtable", "version": 1, "approach": "cardinal", "states": 500}),
            "states",
        ),
        (
            msgpack.packb(
                {
                    "format": "fleet.qtable",
                    "version": 1,
                    "approach": "cardinal",
                    "states": 16,
                    "q": [0.0] * 63,
                    "visits": [0] * 16,
                }
            ),
            "finite numbers",
        ),
        (
            msgpack.packb(
                {
                    "format": "fleet.qtable",
                    "version": 1,
                    "approach": "cardinal",
                    "states": 16,
                    "q": [float("nan")] * 64,
                    "visits": [0] * 16,
                }
            ),
            "finite numbers",
        ),
        (
            msgpack.packb(
                {
                    "format": "fleet.qtable",
                    "version": 1,
                    "approach": "cardinal",
                    "states": 16,
                    "q": [0.0] * 64,
                    "visits": [-1] * 16,
                }
            ),
            "visits",
        ),
    ],
    ids=["bytes", "format", "version", "approach", "states", "short", "nan", "visits"],
)
def test_bad_files_are_refused(tmp_path, data, msg):
    p = tmp_path / "bad.qtable"
    p.write_bytes(data)
    with pytest.raises(QTableError, match=msg):
        QTable.load(p, "cardinal", 16)


def test_missing_file(tmp_path):
    with pytest.raises(QTableError, match="cannot read"):
        QTable.load(tmp_path / "none.qtable")


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "dangling", "huge"])
def test_a_q_table_that_is_no_regular_file_is_one_line(tmp_path, kind):
    # a link to /dev/zero once gave a MemoryError, a FIFO a hang, a dangling link a fresh start
    import os

    from fleet.agent.qtable import MAX_QTABLE_BYTES, QTable
    from fleet.wire.errors import QTableError

    p = tmp_path / "agent-0.qtable"
    if kind == "dev-zero":
        p.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "dangling":
        p.symlink_to(tmp_path / "nowhere")
    else:
        with open(p, "wb") as f:
            f.truncate(MAX_QTABLE_BYTES + 1)
    words = {
        "dev-zero": "not a regular file",
        "fifo": "not a regular file",
        "dangling": "a link to nothing",
        "huge": "larger than",
    }[kind]
    with pytest.raises(QTableError, match=words):
        QTable.load(p)
