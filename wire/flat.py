"""Flat scans as float64 little-endian bytes (a learner host's ``hsense``): packing, unpacking,
and the finiteness check the protocol makes before it reads them. Stdlib only."""

from __future__ import annotations

import array
import sys

__all__ = [
    "all_finite_f64",
    "f64_bytes",
    "f64_list",
]

# A float64 is not finite (an infinity or a NaN) when its 11 exponent bits are all set: in its
# little-endian bytes, the low 7 bits of byte 7 and the high 4 of byte 6. These tables map a
# byte to 1 when its part of the exponent is all ones.
_EXP_HIGH = bytes(int(i & 0x7F == 0x7F) for i in range(256))
_EXP_LOW = bytes(int(i & 0xF0 == 0xF0) for i in range(256))


def all_finite_f64(data: bytes) -> bool:
    """Whether every float64 of little-endian ``data`` (a multiple of 8 bytes) is finite, read
    from the exponent bits with bytes operations only (about 5x quicker than summing the values,
    with no float made)."""
    high = int.from_bytes(data[7::8].translate(_EXP_HIGH), "little")
    return not (high and high & int.from_bytes(data[6::8].translate(_EXP_LOW), "little"))


def f64_bytes(values) -> bytes:
    """Float64 values as the little-endian bytes of a flat scan (``hsense``'s b and d)."""
    a = array.array("d", values)
    if sys.byteorder != "little":
        a.byteswap()
    return a.tobytes()


def f64_list(data: bytes) -> array.array:
    """The float64 values of little-endian bytes, as a stdlib array (``.tolist()`` for a list)."""
    a = array.array("d")
    a.frombytes(data)
    if sys.byteorder != "little":
        a.byteswap()
    return a
