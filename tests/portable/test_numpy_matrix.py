"""The pinned digests under every condition this machine can give: the oldest numpy
pyproject.toml allows (1.26), numpy 2.0 and the installed (newest) one, each with numpy's
vector kernels and with its baseline kernels forced (``NPY_DISABLE_CPU_FEATURES`` naming
every dispatch target), and the Zenoh transport under the oldest numpy's baseline kernels.
Each condition runs in a subprocess of its own; the older numpy releases are installed by
``make venv`` into .venv/numpy/<version> (put ahead on PYTHONPATH)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.run.test_digest_pinned import PINNED, PINNED_ARGS, PINNED_LARGE

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[2]
#: The releases `make venv` installs beside the venv's own numpy (Makefile's PORTABLE_NUMPY).
RELEASES = ("1.26.4", "2.0.2")


def _env(release: str | None, baseline: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "PYTHONPATH")}
    paths = [str(ROOT)]
    if release is not None:
        target = ROOT / ".venv" / "numpy" / release
        if not (target / "numpy").is_dir():
            pytest.skip(f"numpy {release} is not installed in {target} (make venv installs it)")
        paths.insert(0, str(target))
    env["PYTHONPATH"] = os.pathsep.join(paths)
    if baseline:
        names = subprocess.run(
            [sys.executable, "-m", "tests.portable.probe", "--dispatch"],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        ).stdout.split()
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(names)
    return env


CONDITIONS = [(r, b) for r in (*RELEASES, None) for b in (False, True)]


@pytest.mark.parametrize(
    "release,baseline",
    CONDITIONS,
    ids=[f"numpy-{r or 'installed'}-{'baseline' if b else 'vector'}" for r, b in CONDITIONS],
)
def test_the_pinned_runs_give_the_pinned_digests(release, baseline):
    env = _env(release, baseline)
    p = subprocess.run(
        [sys.executable, "-m", "tests.portable.probe"],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    if release is not None:
        assert got["numpy"] == release and str(ROOT / ".venv" / "numpy" / release) in got["numpy_path"]
    if baseline:
        assert got["dispatch_on"] == [], got  # every vector kernel off: numpy's baseline code
    for approach, pinned in PINNED.items():
        assert tuple(got[approach]) == pinned, (approach, got)
    assert tuple(got["large"]) == PINNED_LARGE


def test_the_zenoh_transport_under_the_oldest_numpy_s_baseline_kernels(tmp_path):
    env = _env(RELEASES[0], baseline=True)
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet",
            "run",
            *PINNED_ARGS,
            "--approach",
            "angle-distance",
            "--no-dashboard",
            "--json",
            "--out",
            str(tmp_path / "z"),
        ],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    s = json.loads(p.stdout)
    assert (s["digest"], s["collisions"]) == PINNED["angle-distance"]
