"""Build the documentation site (mkdocs.yml) strictly: a broken link, a missing anchor or an
API reference that names nothing fails it.

    python scripts/build_docs.py                   # into site/ (what `make docs` runs)
    python scripts/build_docs.py --site-dir DIR [--docs-dir DIR]

fleet's rooms are folders mapped onto ``fleet.*`` at install (pyproject's package-dir); the API
reference's static reader needs them under one ``fleet/`` folder, so they are linked into
build/apisrc/fleet/ first.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROOMS = (
    "wire",
    "rules",
    "baggage",
    "world",
    "agent",
    "host",
    "recording",
    "monitor",
    "mediator",
    "env",
    "run",
    "lab",
    "cli",
)


def link_rooms() -> None:
    tree = ROOT / "build" / "apisrc" / "fleet"
    tree.mkdir(parents=True, exist_ok=True)
    for name in [*ROOMS, *(p.name for p in (ROOT / "fleet").glob("*.py"))]:
        target = ROOT / name if name in ROOMS else ROOT / "fleet" / name
        link = tree / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(os.path.relpath(target, tree))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site-dir", type=Path, default=ROOT / "site")
    ap.add_argument("--docs-dir", type=Path, default=None, help="pages to build instead of docs/ (tests)")
    a = ap.parse_args()
    link_rooms()
    config = ROOT / "mkdocs.yml"
    if a.docs_dir is not None:  # the same configuration over other pages
        text = config.read_text().replace("docs_dir: docs", f"docs_dir: {a.docs_dir.resolve()}")
        text = text.replace("paths: [build/apisrc]", f"paths: [{ROOT / 'build' / 'apisrc'}]")
        tmp = Path(tempfile.mkdtemp()) / "mkdocs.yml"
        tmp.write_text(text)
        config = tmp
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    # (not --quiet: it hides the warnings that --strict counts, and a broken link would pass)
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(config),
            "--site-dir",
            str(a.site_dir.resolve()),
        ],
        cwd=ROOT,
        env=env,
    ).returncode


if __name__ == "__main__":
    sys.exit(main())
