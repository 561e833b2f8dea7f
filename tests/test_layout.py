"""The house: one top-level package, a tree of packages with no import cycle, the contract at
the bottom standing on nothing, the lean agent lean, and an installed wheel that holds fleet only."""

import ast
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The folders of the distribution's packages (pyproject.toml's package-dir).
PACKAGES = {"fleet": "fleet", "wire": "fleet.wire", "world": "fleet.world", "agent": "fleet.agent",
            "host": "fleet.host", "monitor": "fleet.monitor", "cli": "fleet.cli", "env": "fleet.env",
            "mediator": "fleet.mediator"}
OLD_TOP_LEVEL = {"world", "agent", "host", "monitor", "cli", "wire", "env", "mediator"}


def imports_of(path: Path):
    """(module imported, at module level?) for every import in a file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "fleet":
        return None
    if len(parts) == 1 or parts[1] not in {p.split(".")[-1] for p in PACKAGES.values()}:
        return "fleet"
    return "fleet." + parts[1]


def package_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {pkg: set() for pkg in PACKAGES.values()}
    for folder, pkg in PACKAGES.items():
        for f in (ROOT / folder).rglob("*.py"):
            if f.name == "__main__.py":
                continue  # an entry point (python -m fleet starts the CLI), not a dependency
            for mod in imports_of(f):
                dep = package_of(mod)
                if dep is not None and dep != pkg:
                    graph[pkg].add(dep)
    return graph


def test_no_two_packages_import_each_other():
    graph = package_graph()

    def cycle_from(start, node, path):
        for dep in graph[node]:
            if dep == start:
                return [*path, dep]
            if dep not in path:
                found = cycle_from(start, dep, [*path, dep])
                if found:
                    return found
        return None

    for pkg in graph:
        assert cycle_from(pkg, pkg, [pkg]) is None, f"import cycle: {' -> '.join(cycle_from(pkg, pkg, [pkg]))}"


def test_the_contract_stands_on_nothing_and_the_learner_on_the_contract():
    graph = package_graph()
    assert graph["fleet.wire"] <= {"fleet"}           # only fleet.runtime beneath it
    assert graph["fleet"] == set()                     # fleet.runtime and fleet.options: stdlib only
    assert graph["fleet.agent"] <= {"fleet", "fleet.wire"}
    assert graph["fleet.world"] <= {"fleet", "fleet.wire"}
    assert graph["fleet.monitor"] <= {"fleet", "fleet.wire"}
    assert graph["fleet.host"] <= {"fleet", "fleet.wire", "fleet.agent"}
    assert graph["fleet.mediator"] <= {"fleet", "fleet.wire"}
    for folder in ("wire", "agent"):
        for f in (ROOT / folder).rglob("*.py"):
            bad = {m.split(".")[0] for m in imports_of(f)} & {"numpy", "typer"}
            assert not bad, f"{f} imports {bad}"


def test_every_import_names_the_fleet_package():
    for f in [*ROOT.glob("*/**/*.py")]:
        if ".venv" in f.parts or "runs" in f.parts:
            continue
        old = {m.split(".")[0] for m in imports_of(f)} & OLD_TOP_LEVEL
        assert not old, f"{f.relative_to(ROOT)} imports {old}: import fleet.{old.pop()}"


def test_python_dash_m_fleet_is_the_command():
    r = subprocess.run([sys.executable, "-m", "fleet", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "experiment" in r.stdout


@pytest.mark.slow
def test_the_wheel_installs_one_top_level_package(tmp_path):
    wheel_dir = tmp_path / "wheel"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheel_dir), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = wheel_dir.glob("fleet-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"fleet"}, tops
    assert "fleet/monitor/static/app.js" in names and "fleet/wire/messages.py" in names
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    code = "import fleet.world.sim, fleet.agent.node; print(fleet.world.sim.__file__)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path,
                       env={**os.environ, "PYTHONPATH": str(target)})
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().startswith(str(target))   # the installed copy, not the repository's folders
