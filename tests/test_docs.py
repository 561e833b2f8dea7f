"""The documentation site builds with no warning (strict), and a broken link fails it."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs", reason="the docs extra is not installed (pip install 'fleet[docs]')")
pytest.importorskip("mkdocstrings", reason="the docs extra is not installed (pip install 'fleet[docs]')")
pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
BUILD = [sys.executable, str(ROOT / "scripts" / "build_docs.py")]


def test_the_site_builds_strictly_with_the_api_reference(tmp_path):
    r = subprocess.run(
        [*BUILD, "--site-dir", str(tmp_path / "site")], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "FleetParallelEnv" in api and "open_recording" in api and "atan2_deg" in api


def test_a_broken_link_fails_the_build(tmp_path):
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs)
    (docs / "index.md").write_text((docs / "index.md").read_text() + "\n[gone](no-such-page.md)\n")
    r = subprocess.run(
        [*BUILD, "--site-dir", str(tmp_path / "site"), "--docs-dir", str(docs)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode != 0 and "no-such-page.md" in r.stdout + r.stderr
