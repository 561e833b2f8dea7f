"""TOML files read with one set of checks: a regular file, a size cap, one-line errors.

``tomllib`` is the standard library's from Python 3.11; on 3.10 the ``tomli`` package (the
same parser, a dependency there only) stands in."""

from __future__ import annotations

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from fleet.wire.errors import ConfigError

__all__ = ["read_capped", "read_toml", "tomllib"]


def read_capped(path: Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of the file ``path``; ConfigError ("<what> <path>: ...", one line) when it is
    missing, not a regular file (a FIFO would block, /dev/zero never end) or larger than
    ``max_bytes``."""
    try:
        if not path.exists():
            raise ConfigError(f"{what} {path}: no such file")
        if not path.is_file():
            raise ConfigError(f"{what} {path}: not a regular file")
        with open(path, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as e:
        raise ConfigError(f"{what} {path}: {e.strerror or e}") from None
    if len(raw) > max_bytes:
        raise ConfigError(f"{what} {path}: larger than {max_bytes >> 10} KiB")
    return raw


def read_toml(path: Path, max_bytes: int, what: str = "file") -> dict:
    """The parsed table of the TOML file ``path``; ConfigError (one line) as ``read_capped``
    says, or when it is not UTF-8 or not TOML."""
    raw = read_capped(path, max_bytes, what)
    try:
        return tomllib.loads(raw.decode())
    except RecursionError:
        raise ConfigError(f"{what} {path}: nested too deep") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ConfigError(f"{what} {path}: not valid TOML ({str(e).splitlines()[0][:120]})") from None
