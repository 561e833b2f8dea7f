"""Replay the committed results from HEAD: every run of docs/results (and, named on the command
line, of its congestion study) run again with its seed and duration, its digest compared with
runs.csv.

    python scripts/replay_results.py                 # every run (about as long as the experiments)
    python scripts/replay_results.py --per-experiment 1 --jobs 2
"""

import argparse
import sys
from pathlib import Path

from fleet.lab.runs import replay_rows

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="*", type=Path, default=[ROOT / "docs" / "results"])
    ap.add_argument(
        "--per-experiment",
        type=int,
        default=None,
        help="only N runs of each experiment (the quickest when committed)",
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--work-dir",
        type=Path,
        default=None,
        help="where the replayed runs go; the runs already there are read, not run again",
    )
    a = ap.parse_args()
    total = matched = 0
    for d in a.dirs:
        rows = replay_rows(d, a.per_experiment, a.jobs, a.work_dir)
        for r in rows:
            if not r["match"]:
                print(
                    f"differs: {d.name} {r['experiment']} {r['condition']!r} seed {r['seed']}: "
                    f"{r['digest'][:12]} committed, {r['replayed'][:12]} replayed"
                )
        total += len(rows)
        matched += sum(r["match"] for r in rows)
    print(f"{matched} of {total} committed runs replay with the same digest")
    return 0 if matched == total else 1


if __name__ == "__main__":
    sys.exit(main())
