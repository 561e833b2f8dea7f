"""Run the pinned runs in this interpreter and print their digests as one JSON object (with the
numpy release and the vector kernels it dispatches to): tests/portable/test_numpy_matrix.py runs
it under each numpy and kernel setting."""

import json
import sys
import tempfile
from pathlib import Path

import numpy

from fleet.run.inproc import run_inproc
from tests.run.test_digest_pinned import large_spec, pinned_spec


def dispatch() -> tuple[list, dict]:
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return list(__cpu_dispatch__), __cpu_features__


if __name__ == "__main__":
    names, on = dispatch()
    if sys.argv[1:] == ["--dispatch"]:
        print(" ".join(names))
        sys.exit(0)
    out = {
        "numpy": numpy.__version__,
        "numpy_path": numpy.__file__,
        "dispatch_on": [n for n in names if on.get(n)],
    }
    tmp = Path(tempfile.mkdtemp())
    for approach in ("angle-distance", "cardinal"):
        s = run_inproc(pinned_spec(approach, tmp / approach), progress=False)
        out[approach] = [s["digest"], s["collisions"]]
    s = run_inproc(large_spec(tmp / "large"), progress=False)
    out["large"] = [s["digest"], s["collisions"]]
    print(json.dumps(out))
