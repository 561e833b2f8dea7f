"""Redraw docs/architecture.md's import diagram from the code (the block between its
``imports:begin`` and ``imports:end`` markers): one arrow per pair of rooms where a module of the
first imports one of the second, imports inside functions included, entry points (__main__)
left out. tests/test_layout.py fails while the page is out of date.

    python scripts/draw_architecture.py          # rewrite the block
    python scripts/draw_architecture.py --check  # exit 1 if it is out of date
"""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "architecture.md"
#: Folder -> package, in the order the diagram lists them (the ground first).
ROOMS = {
    "fleet": "fleet",
    "wire": "fleet.wire",
    "rules": "fleet.rules",
    "baggage": "fleet.baggage",
    "world": "fleet.world",
    "agent": "fleet.agent",
    "host": "fleet.host",
    "recording": "fleet.recording",
    "monitor": "fleet.monitor",
    "mediator": "fleet.mediator",
    "env": "fleet.env",
    "run": "fleet.run",
    "lab": "fleet.lab",
    "cli": "fleet.cli",
}
BEGIN, END = "<!-- imports:begin -->", "<!-- imports:end -->"


def modules() -> dict[str, Path]:
    """Every module of the distribution, by its import name."""
    out = {}
    for folder, pkg in ROOMS.items():
        for f in sorted((ROOT / folder).glob("*.py")):
            out[pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"] = f
    return out


def imports(path: Path, known: dict) -> set[str]:
    """The fleet modules a file imports, anywhere in it (``from fleet.x import y`` names the
    module fleet.x.y where that is one, else fleet.x)."""
    deps = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and node.module
            and node.module.startswith("fleet")
        ):
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                deps.add(sub if sub in known else node.module)
        elif isinstance(node, ast.Import):
            deps |= {a.name for a in node.names if a.name.startswith("fleet")}
    return {d for d in deps if d in known}


def module_graph() -> dict[str, set[str]]:
    known = modules()
    return {m: imports(f, known) - {m} for m, f in known.items() if f.name != "__main__.py"}


def room_of(module: str, known: dict) -> str:
    return module if known[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def room_graph() -> dict[str, set[str]]:
    known = modules()
    graph: dict[str, set[str]] = {pkg: set() for pkg in ROOMS.values()}
    for m, deps in module_graph().items():
        for d in deps:
            a, b = room_of(m, known), room_of(d, known)
            if a != b:
                graph[a].add(b)
    return graph


def diagram() -> str:
    names = {pkg: ("face" if folder == "fleet" else folder) for folder, pkg in ROOMS.items()}
    order = list(ROOMS.values())
    g = room_graph()
    lines = ["```mermaid", "flowchart BT"]
    for a in order:
        for b in sorted(g[a], key=order.index):
            lines.append(f'  {a.replace(".", "_")}["{names[a]}"] --> {b.replace(".", "_")}["{names[b]}"]')
    lines.append("```")
    return "\n".join(lines)


def page_with_diagram() -> str:
    text = PAGE.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{diagram()}\n{END}{tail}"


if __name__ == "__main__":
    new = page_with_diagram()
    if sys.argv[1:] == ["--check"]:
        sys.exit(0 if new == PAGE.read_text() else 1)
    PAGE.write_text(new)
