"""The simulation's modules use only arithmetic that IEEE-754 rounds the same on every machine
(docs/protocol.md, "Arithmetic"): no libm or numpy transcendental function, no pow, no
reduction whose order numpy or Python may change. Drawing (world/render.py) may.

A line may carry ``# portable: <why>`` where a banned name is used on integers (``sum`` of
counts, say): the reason is then read by whoever reviews it.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The packages on the simulation's path, and the files of theirs that only draw.
SIMULATION = ("world", "agent", "host", "mediator", "env")
DRAWING = {"world/render.py"}
ARITH = "wire/arith.py"  # the portable functions themselves (floor, sqrt and isqrt only)

TRANSCENDENTAL = {
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sinh",
    "cosh",
    "tanh",
    "asinh",
    "acosh",
    "atanh",
    "hypot",
    "dist",
    "degrees",
    "radians",
    "exp",
    "exp2",
    "expm1",
    "log",
    "log1p",
    "log2",
    "log10",
    "pow",
    "cbrt",
    "erf",
    "erfc",
    "gamma",
    "lgamma",
}
NUMPY_ONLY = {
    "arcsin",
    "arccos",
    "arctan",
    "arctan2",
    "arcsinh",
    "arccosh",
    "arctanh",
    "deg2rad",
    "rad2deg",
    "power",
    "float_power",
    "logaddexp",
    "mean",
    "average",
    "dot",
    "vdot",
    "inner",
    "matmul",
    "einsum",
    "linalg",
    "std",
    "var",
    "prod",
    "nansum",
    "nanmean",
    "polyval",
    "linspace",
    "sum",
}
#: Array methods that reduce: exact on integers and booleans only (mark those lines).
REDUCTIONS = {"mean", "sum", "dot", "prod", "std", "var", "cumprod"}
#: Names that are fine on floats: exactly rounded on every machine.
ALLOWED_MATH = {
    "sqrt",
    "floor",
    "ceil",
    "isfinite",
    "isnan",
    "isinf",
    "copysign",
    "fabs",
    "fmod",
    "fsum",
    "isqrt",
    "inf",
    "nan",
    "pi",
    "trunc",
    "frexp",
    "ldexp",
}


def simulation_files() -> list[Path]:
    files = [f for pkg in SIMULATION for f in sorted((ROOT / pkg).rglob("*.py"))]
    return [f for f in files if f.relative_to(ROOT).as_posix() not in DRAWING] + [ROOT / ARITH]


def violations(path: Path) -> list[str]:
    src = path.read_text()
    lines = src.splitlines()
    out = []

    tree = ast.parse(src)
    # each node's innermost simple statement: its reason may stand on any of its lines (the
    # formatter splits a long statement over several)
    statement = {}
    for stmt in ast.walk(tree):
        if isinstance(stmt, ast.stmt) and not hasattr(stmt, "body"):
            for child in ast.walk(stmt):
                statement[child] = stmt

    def bad(node, what):
        where = statement.get(node, node)
        if not any("# portable:" in x for x in lines[where.lineno - 1 : where.end_lineno]):
            out.append(f"{path.name}:{node.lineno}: {what}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            mod, name = node.value.id, node.attr
            if mod == "math" and name not in ALLOWED_MATH:
                bad(node, f"math.{name}")
            elif mod in ("np", "numpy") and (name in TRANSCENDENTAL or name in NUMPY_ONLY):
                bad(node, f"np.{name}")
        elif (
            isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("pow", "sum")
        ):
            bad(node, f"{node.func.id}() (pow is libm's; sum() of floats changed in Python 3.12: math.fsum)")
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            left = node.left
            if not (isinstance(left, ast.Constant) and isinstance(left.value, int)):
                bad(node, "** (libm's pow for floats: write the products)")
        if (
            isinstance(node, ast.Attribute)
            and node.attr in REDUCTIONS
            and not (isinstance(node.value, ast.Name) and node.value.id in ("np", "numpy", "math"))
        ):
            bad(node, f".{node.attr}() (a reduction: exact on integers only)")
    return sorted(out, key=lambda v: int(v.split(":")[1]))


@pytest.mark.parametrize("path", simulation_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_simulation_uses_portable_arithmetic_only(path):
    assert violations(path) == []


def test_the_lint_catches_what_it_bans(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import math\nimport numpy as np\n"
        "a = math.atan2(1, 2)\nb = np.hypot(1, 2)\nc = x ** 0.5\nd = sum(xs)\ne = xs.mean()\n"
        "f = np.degrees(1)\ng = 2 ** 63\nh = math.sqrt(2)\ni = sum(xs)  # portable: integers\n"
    )
    got = violations(bad)
    assert [v.split(": ", 1)[0].rsplit(":", 1)[1] for v in got] == ["3", "4", "5", "6", "7", "8"]
