"""The layout's rules, checked by ruff: zenoh only in process and protocol modules, style."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> str:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (pip install '.[test]')")
    return ruff


def test_ruff_clean():
    # E501 included: no line over pyproject.toml's 110 characters
    r = subprocess.run([_ruff(), "check", "."], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_layout_is_the_formatter_s():
    # the formatter lays the code out (`make format`): a file is as long as its ideas need
    r = subprocess.run(
        [_ruff(), "format", "--check", "."], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, "run `make format`: " + r.stdout + r.stderr
