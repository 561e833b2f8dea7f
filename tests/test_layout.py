"""The house: one top-level package; rooms that import only what docs/architecture.md allows,
no circle between modules (imports inside functions included), the page's diagram current, the
lean agent lean, no private name imported from another module, ``__all__`` in every public
module, and an installed wheel that holds fleet only."""

import ast
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The folders of the distribution's packages (pyproject.toml's package-dir).
PACKAGES = {
    "fleet": "fleet",
    "wire": "fleet.wire",
    "rules": "fleet.rules",
    "baggage": "fleet.baggage",
    "world": "fleet.world",
    "agent": "fleet.agent",
    "host": "fleet.host",
    "recording": "fleet.recording",
    "monitor": "fleet.monitor",
    "cli": "fleet.cli",
    "env": "fleet.env",
    "mediator": "fleet.mediator",
    "lab": "fleet.lab",
    "run": "fleet.run",
}
OLD_TOP_LEVEL = {
    "world",
    "agent",
    "host",
    "monitor",
    "cli",
    "wire",
    "env",
    "mediator",
    "lab",
    "run",
    "rules",
    "baggage",
    "recording",
}


def imports_of(path: Path):
    """(module imported, at module level?) for every import in a file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def _draw():
    """scripts/draw_architecture.py, imported by path (scripts/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "draw_architecture", ROOT / "scripts" / "draw_architecture.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def allowed_imports() -> dict[str, set[str]]:
    """docs/architecture.md's table of rooms: package -> the packages it may import."""
    out = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[1].startswith("`") and cells[1].endswith("/`"):
            pkg = PACKAGES[cells[1].strip("`/")]
            out[pkg] = set() if cells[3].startswith("(") else {c.strip() for c in cells[3].split(",")}
    return out


def test_the_architecture_page_names_every_room():
    assert set(allowed_imports()) == set(PACKAGES.values())


def test_every_import_between_rooms_is_one_the_architecture_page_allows():
    allowed, graph = allowed_imports(), _draw().room_graph()
    bad = {f"{a} -> {b}" for a, deps in graph.items() for b in deps if b not in allowed[a]}
    assert not bad, f"imports docs/architecture.md does not allow: {sorted(bad)}"


def circles_of(graph: dict) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's)."""
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return circles


def test_no_circle_between_modules_even_inside_functions():
    assert circles_of(_draw().module_graph()) == []


def test_the_layout_test_catches_a_circle_and_a_forbidden_import(tmp_path, monkeypatch):
    draw = _draw()
    graph = draw.module_graph()
    graph["fleet.wire.keys"] = graph["fleet.wire.keys"] | {"fleet.world.sim"}  # the ground importing a room
    monkeypatch.setattr(draw, "module_graph", lambda: graph)
    rooms = draw.room_graph()
    assert "fleet.world" in rooms["fleet.wire"] and "fleet.world" not in allowed_imports()["fleet.wire"]
    graph["fleet.lab.conditions"] = graph["fleet.lab.conditions"] | {"fleet.lab.congestion"}  # the old circle
    assert any({"fleet.lab.conditions", "fleet.lab.congestion"} <= set(c) for c in circles_of(graph))


def test_the_architecture_diagram_is_current():
    assert _draw().page_with_diagram() == (ROOT / "docs" / "architecture.md").read_text(), (
        "docs/architecture.md's diagram is out of date: python scripts/draw_architecture.py"
    )


def test_the_lean_learner_imports_neither_numpy_nor_typer():
    for folder in ("wire", "agent"):
        for f in (ROOT / folder).rglob("*.py"):
            bad = {m.split(".")[0] for m in imports_of(f)} & {"numpy", "typer"}
            assert not bad, f"{f} imports {bad}"


def local_imports_without_reason(path: Path) -> list[str]:
    """The imports inside functions of ``path`` whose line gives no reason (``# lazy: ...``)."""
    text = path.read_text()
    lines = text.splitlines()
    bad = []
    for fn in ast.walk(ast.parse(text)):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                # (the reason may stand on any line of the statement: the formatter splits long ones)
                if not isinstance(node, (ast.Import, ast.ImportFrom)):
                    continue
                if not any("lazy:" in x for x in lines[node.lineno - 1 : node.end_lineno]):
                    bad.append(f"{path.name}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    return sorted(set(bad))


def test_imports_inside_functions_say_why():
    # imports stand at the top of a module unless a lean process, the CLI's start or an
    # optional extra keeps them inside a function, and then the line says which
    bad = [
        b
        for folder in PACKAGES
        for f in sorted((ROOT / folder).rglob("*.py"))
        for b in local_imports_without_reason(f)
    ]
    assert bad == []


def test_the_reason_check_catches_a_silent_local_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    import json  # lazy: a reason\n    import os\n    return os, json\n")
    assert local_imports_without_reason(f) == ["m.py:3: import os"]


def test_every_import_names_the_fleet_package():
    for f in [*ROOT.glob("*/**/*.py")]:
        if ".venv" in f.parts or "runs" in f.parts:
            continue
        old = {m.split(".")[0] for m in imports_of(f)} & OLD_TOP_LEVEL
        assert not old, f"{f.relative_to(ROOT)} imports {old}: import fleet.{old.pop()}"


def test_imports_from_the_checkout_s_root_find_every_room():
    # the checkout's fleet/ folder (the face) shares the package's name: from the root, the
    # editable install must still map each fleet.* room to its folder (the Makefile silences
    # setuptools' warning about it on that ground)
    code = "import fleet.world.sim, fleet.lab.runs, fleet.wire.arith; print(fleet.world.sim.__file__)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()) == ROOT / "world" / "sim.py"


def test_python_dash_m_fleet_is_the_command():
    r = subprocess.run([sys.executable, "-m", "fleet", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "experiment" in r.stdout


@pytest.mark.slow
def test_the_wheel_installs_one_top_level_package(tmp_path):
    wheel_dir = tmp_path / "wheel"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheel_dir), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = wheel_dir.glob("fleet-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"fleet"}, tops
    assert "fleet/monitor/static/app.js" in names and "fleet/wire/messages.py" in names
    target = tmp_path / "site"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    code = "import fleet.world.sim, fleet.agent.node; print(fleet.world.sim.__file__)"
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(target)},
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().startswith(str(target))  # the installed copy, not the repository's folders


def source_modules(root: Path = ROOT):
    """Every module of the distribution's packages (their folders), as (path, dotted name)."""
    for folder, package in PACKAGES.items():
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            yield path, ".".join([package, *parts])


def private_imports(paths) -> list[str]:
    """``file:line module.name`` of every private name (``_x``) imported from a fleet module."""
    bad = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fleet"):
                bad += [
                    f"{path}:{node.lineno} {node.module}.{a.name}"
                    for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")
                ]
    return bad


def without_all(paths) -> list[str]:
    """The public modules among ``paths`` (not a package's __init__, not a _private one) that
    do not say what they export (``__all__``)."""
    missing = []
    for path in paths:
        if path.name == "__init__.py" or path.name.startswith("_"):
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        targets = [
            t
            for node in tree.body
            if isinstance(node, (ast.Assign, ast.AnnAssign))
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
        ]
        if not any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            missing.append(str(path))
    return missing


def test_no_private_name_is_imported_from_another_module():
    # a name starting with _ is its module's own: a module that needs another's makes it public
    # (documented) or the code moves to where it is used; the tests are held to it too
    paths = [p for p, _ in source_modules()] + sorted((ROOT / "tests").rglob("*.py"))
    bad = private_imports(paths)
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_every_public_module_says_what_it_exports():
    missing = without_all(p for p, _ in source_modules())
    assert not missing, "modules without __all__: " + ", ".join(missing)


def test_the_two_checks_see_what_they_look_for(tmp_path):
    bad, good = tmp_path / "bad.py", tmp_path / "good.py"
    bad.write_text("from fleet.wire.arith import (\n    D2R,\n    _hidden,\n)\nx = 1\n")
    good.write_text('from fleet.wire.arith import D2R\n\n__all__ = ["x"]\nx = D2R\n')
    assert private_imports([bad, good]) == [f"{bad}:1 fleet.wire.arith._hidden"]
    init = tmp_path / "__init__.py"
    init.write_text("x = 1\n")
    assert without_all([bad, good, init]) == [str(bad)]
