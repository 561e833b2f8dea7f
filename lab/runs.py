"""How the lab's runs run: one run as a pure function of its job (``run_job``, wherever an executor
puts it), a store of finished runs (resumable), ``run_work`` (every job on an executor, with a
progress bar), runs.csv, and ``replay_rows`` (the committed runs again, their digests compared)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from fleet import __version__
from fleet.lab.conditions import Condition, condition_of, learns, slug
from fleet.runtime import atomic_write, json_text
from fleet.wire.errors import ConfigError, RunError
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.spec import RunSpec
from fleet.wire.world_config import WorldConfig

__all__ = [
    "BAG_COLUMNS",
    "Bar",
    "MAX_RESULT_BYTES",
    "memory_job",
    "replay_rows",
    "ResultStore",
    "RUN_COLUMNS",
    "run_hash",
    "run_job",
    "run_work",
    "warm_up",
    "write_runs",
]


def run_job(job: dict) -> dict:
    """One run, wherever it runs (a local worker process, a Dask worker on another machine): in
    a directory of its own there, returned whole (its summary, its per-second series and its
    files, with that directory's path replaced by ``job["out"]``), for the sweep's process to
    write. Nothing is written where it is run but a temporary directory."""

    from fleet.lab.executors import where  # lazy: imported at the CLI's start, kept light
    from fleet.run.inproc import run_inproc  # lazy: imported at the CLI's start, kept light

    cond: Condition = job["condition"]
    with tempfile.TemporaryDirectory(prefix="fleet-run-") as d:
        tmp = Path(d) / "run"
        tables = None
        if job.get("tables"):  # the learners start from these (a warm-up's: the job carries them)
            tables = Path(d) / "tables"
            tables.mkdir()
            for name, data in job["tables"].items():
                (tables / Path(name).name).write_bytes(data)
        spec = RunSpec(
            world=WorldConfig(**{**cond.world, "seed": job["seed"]}),
            learner=LearnerConfig(**cond.learner),
            run=re.sub(r"[^A-Za-z0-9_-]", "_", f"{cond.experiment}-{slug(cond.name)}-s{job['seed']}")[:64],
            duration=job["duration"],
            clock="lockstep",
            transport=job["transport"],
            out=tmp,
            qtables_in=tables,
        )
        if job["transport"] == "zenoh":
            from fleet.run.supervisor import run_fleet  # lazy: only when this feature is on

            summary = run_fleet(spec, progress=False, record=job.get("record", False))
        else:
            summary = run_inproc(
                spec,
                progress=False,
                write_qtables=bool(job.get("keep_tables")),
                record=job.get("record", False),
            )
        with open(tmp / "series.csv", newline="") as f:
            series = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        files = {p.relative_to(tmp).as_posix(): p.read_bytes() for p in sorted(tmp.rglob("*")) if p.is_file()}
    old, new = json.dumps(str(tmp))[1:-1].encode(), json.dumps(str(job["out"]))[1:-1].encode()
    files = {
        k: (v.replace(old, new) if k.endswith((".json", ".csv", ".md")) else v) for k, v in files.items()
    }
    summary = json.loads(json_text(summary).encode().replace(old, new))

    return {
        "experiment": cond.experiment,
        "condition": cond.name,
        "seed": job["seed"],
        "summary": summary,
        "series": series,
        "files": files,
        "ran_on": where(),
        "fleet": __version__,
    }


def memory_job(job: dict) -> dict:
    """A short Zenoh fleet, for the memory of every process (the paper's Fig. 11)."""
    from fleet.run.supervisor import run_fleet  # lazy: imported at the CLI's start, kept light

    cond: Condition = job["condition"]
    spec = RunSpec(
        world=WorldConfig(**{**cond.world, "seed": 1}),
        learner=LearnerConfig(**cond.learner),
        run=f"mem-{slug(cond.name)}",
        duration=job["duration"],
        clock="lockstep",
        transport="zenoh",
        out=Path(job["out"]),
    )
    s = run_fleet(spec, progress=False)
    return {"condition": cond.name, "rss_mb": s["rss_mb"], "processes": s["processes"]}


def _config_key(w: dict) -> str:
    """What defines a run's outcome: equal keys, equal runs (a run is a pure function of it)."""
    c: Condition = w["condition"]
    key = [c.world, c.learner, w["seed"], w["duration"], w["transport"], w.get("record", False)]
    if w.get("tables") or w.get("keep_tables"):  # (a warm-up's tables in, or its tables kept)
        digest = hashlib.sha256()
        for name in sorted(w.get("tables") or {}):
            digest.update(name.encode() + b"\0" + w["tables"][name])
        key += [digest.hexdigest(), bool(w.get("keep_tables"))]
    return json.dumps(key, sort_keys=True)


def run_hash(w: dict) -> str:
    """The name a run's result is stored under: a hash of its configuration and of the fleet
    version that ran it (another version may give other figures, so its results are not reused)."""

    return hashlib.sha256(f"{__version__}\n{_config_key(w)}".encode()).hexdigest()[:24]


#: The largest result file a store reads (a run's summary and per-second series: tens of KB).
MAX_RESULT_BYTES = 64 << 20


class ResultStore:
    """One JSON file per finished run, ``<dir>/<run hash>.json``, written whole or not at all
    (after the run's files): what a sweep or an experiment started again does not run again."""

    def __init__(self, directory: Path) -> None:
        self.dir = Path(directory)

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.json"

    def load(self, key: str, job: dict | None = None) -> dict | None:
        """The stored result of run ``key`` (for ``job``: only if it names the same experiment,
        condition and seed); None if missing, unreadable or not that run's (it runs again)."""
        p = self.path(key)
        try:
            if not p.is_file() or p.stat().st_size > MAX_RESULT_BYTES:
                return None
            r = json.loads(p.read_text())
        except (OSError, ValueError, RecursionError):
            return None
        if not (
            isinstance(r, dict)
            and r.get("key") == key
            and isinstance(r.get("summary"), dict)
            and isinstance(r.get("series"), list)
            and all(isinstance(row, dict) for row in r["series"])
        ):
            return None
        if job is not None:
            cond = job["condition"]
            if (r.get("experiment"), r.get("condition"), r.get("seed")) != (
                cond.experiment,
                cond.name,
                job["seed"],
            ):
                return None  # (a file named for one run that holds another's)
        return r

    def save(self, key: str, result: dict) -> None:

        keep = {k: v for k, v in result.items() if k != "files"}
        atomic_write(self.path(key), (json_text({**keep, "key": key}) + "\n").encode())

    def drop(self, key: str) -> None:
        try:
            self.path(key).unlink()
        except FileNotFoundError:
            pass


def _write_files(out: Path, files: dict[str, bytes]) -> None:

    for rel, data in files.items():
        atomic_write(out / rel, data)


def run_work(
    work: list[dict],
    jobs: int = 1,
    label: str = "experiments",
    executor=None,
    store: ResultStore | None = None,
    resume: bool = False,
) -> tuple[list[dict], dict]:
    """Run every job of ``work`` on ``executor`` (default: ``jobs`` local processes), with a
    progress bar; returns one result per job and the counts (runs run, resumed, retried). Each
    finished run's files are written to its ``out`` and its result to ``store`` at once. With
    ``resume``, a run whose result is stored (and whose directory is there) is not run again;
    without, the runs' old directories and results are replaced. A configuration listed by
    several experiments (the sensitivity experiment's reference conditions are the approaches
    experiment's) runs once, and its run directory is copied to the other places."""

    from fleet.lab.executors import LocalExecutor  # lazy: imported at the CLI's start, kept light

    executor = executor or LocalExecutor(jobs)
    first: dict[str, dict] = {}
    copies: list[tuple[dict, dict]] = []
    for w in work:
        k = run_hash(w)
        if k in first:
            copies.append((w, first[k]))
        else:
            first[k] = w
    results: dict[str, dict] = {}
    todo: dict[str, dict] = {}
    for k, w in first.items():
        old = store.load(k, w) if (store is not None and resume) else None
        if old is not None and (Path(w["out"]) / "summary.json").exists():
            results[k] = old
            continue
        if Path(w["out"]).exists():
            shutil.rmtree(w["out"])  # a rerun replaces its runs
        if store is not None:
            store.drop(k)
        todo[k] = w
    if results:
        sys.stderr.write(
            f"{label}: {len(results)} of {len(first)} runs already done (resumed), {len(todo)} to run\n"
        )
    bar = Bar(len(todo), label)

    def done(k: str, r: dict) -> None:
        if k in results:  # (an executor hands a key over once; a store's write is idempotent anyway)
            return
        if r.get("fleet") != __version__:  # another version's figures are not this one's
            raise RunError(
                f"the worker at {r.get('ran_on')} runs fleet {r.get('fleet')}, this is {__version__}: "
                "install the same version on every machine"
            )
        _write_files(Path(todo[k]["out"]), r.get("files", {}))
        r = {key: v for key, v in r.items() if key != "files"}
        if store is not None:
            store.save(k, r)
        results[k] = r
        bar.step(f"{r['experiment']}: {r['condition']} seed {r['seed']}")

    if todo:
        executor.run(run_job, todo, done)
    out = [results[k] for k in first]
    for w, orig in copies:
        if Path(w["out"]).exists():
            shutil.rmtree(w["out"])
        shutil.copytree(orig["out"], w["out"])
        cond: Condition = w["condition"]
        out.append({**results[run_hash(orig)], "experiment": cond.experiment, "condition": cond.name})
    return out, {
        "runs": len(first),
        "ran": len(todo),
        "resumed": len(first) - len(todo),
        "retried": getattr(executor, "retried", 0),
        "executor": executor.name,
    }


class Bar:
    """A progress bar on stderr (one rewritten line on a terminal, a line per run otherwise)."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label, self.done = total, label, 0
        self.t0 = time.monotonic()
        self.tty = sys.stderr.isatty()

    def step(self, what: str) -> None:
        self.done += 1
        el = time.monotonic() - self.t0
        eta = el / self.done * (self.total - self.done)
        n = 30
        fill = int(n * self.done / self.total)
        line = (
            f"{self.label} [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} "
            f"{el:5.0f}s elapsed, ~{eta:4.0f}s left  {what}"
        )
        sys.stderr.write(("\r\x1b[2K" + line) if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


RUN_COLUMNS = (
    "collisions",
    "collision_events",
    "leaves",
    "distance",
    "collisions_per_distance",
    "decisions",
    "mean_reward",
    "negative_rewards",
    "collisions_per_agent_second",
    "obstacle_collisions",
    "agent_collisions",
    # contact and jams (docs/formats.md, "Contacts, stuck carts and deadlocks"; empty for a
    # result stored before them)
    "contacts",
    "stuck_seconds",
    "deadlocks",
    "deadlocked_seconds",
    "ticks",
    "wall_seconds",
)


#: A scenario's bag figures in runs.csv (the summary's ``bags``), where any run has them.
BAG_COLUMNS = (
    "bags",
    "delivered",
    "per_hour",
    "delivery_p50_s",
    "delivery_p95_s",
    "waiting",
    "utilisation",
    "reassigned",
)


def _bag_row(s: dict) -> tuple:
    b = s.get("bags") or {}
    d = b.get("delivery_s") or {}
    return (
        b.get("bags"),
        b.get("delivered"),
        b.get("per_hour"),
        d.get("p50"),
        d.get("p95"),
        b.get("waiting"),
        b.get("utilisation"),
        b.get("reassigned"),
    )


def write_runs(out: Path, results: list[dict]) -> None:
    """``out``/runs.csv: one row per run (``RUN_COLUMNS``, the bag figures where any run has them,
    its memory and its digest), in ``results``' order."""
    bags = any(r["summary"].get("bags") for r in results)
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            (
                "experiment",
                "condition",
                "seed",
                *RUN_COLUMNS,
                *(f"bags_{c}" for c in BAG_COLUMNS if bags),
                "rss_world_mb",
                "rss_agent_max_mb",
                "digest",
            )
        )
        for r in results:
            s = r["summary"]
            w.writerow(
                (
                    r["experiment"],
                    r["condition"],
                    r["seed"],
                    *(s.get(c) for c in RUN_COLUMNS),
                    *(_bag_row(s) if bags else ()),
                    s["rss_mb"]["world"],
                    s["rss_mb"]["agent_max"],
                    s.get("digest"),
                )
            )


def _wall(row: dict) -> float:
    """A runs.csv row's committed wall seconds (a missing or unreadable one sorts last)."""
    try:
        w = float(row.get("wall_seconds") or "inf")
    except ValueError:
        return math.inf
    return w if w == w else math.inf


def warm_up(
    conditions: list[Condition],
    duration: float,
    seed: int,
    out: Path,
    jobs: int = 1,
    executor=None,
    store: ResultStore | None = None,
    resume: bool = False,
) -> dict[str, dict[str, bytes]]:
    """One training run per condition (``seed``, ``duration`` simulated seconds, in process),
    its Q-tables kept: {condition name: {table file: bytes}}, which the measured runs' jobs
    carry (``tables``) so that they start from a trained fleet. The throughput experiment runs
    it, and its replay runs it again (the same seed: the same tables)."""
    train = [
        {
            "condition": c,
            "seed": seed,
            "duration": duration,
            "transport": "inproc",
            "keep_tables": True,
            "out": str(out / slug(c.name)),
            "record": False,
        }
        for c in conditions
    ]
    run_work(train, jobs, label="warm-up", executor=executor, store=store, resume=resume)
    return {
        c.name: {p.name: p.read_bytes() for p in sorted((Path(w["out"]) / "qtables").glob("agent-*.qtable"))}
        for c, w in zip(conditions, train)
    }


def replay_rows(
    results_dir: Path,
    per_experiment: int | None = None,
    jobs: int = 1,
    work_dir: Path | None = None,
    group=None,
) -> list[dict]:
    """Run again the committed runs of ``results_dir`` (its runs.csv and, for each experiment,
    the duration figures.json states) and compare each digest with the row's: a list of
    {experiment, condition, seed, digest (committed), replayed, match}. ``per_experiment``:
    only that many runs of each experiment (those that took the least wall time when committed,
    the first row of equals first), else every run; ``group`` (a function of a runs.csv row,
    default its experiment) says what "each" is: ``per_experiment`` runs of each group. ``work_dir``: where
    the replayed runs go; a run already there (its summary.json written: an interrupted replay)
    is read, not run again."""

    figures = json.loads((results_dir / "figures.json").read_text())
    meta = figures.get("meta", {})
    durations = meta.get("durations") or {"congestion": meta.get("duration")}
    with open(results_dir / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if per_experiment is not None:  # the quickest first (a stable sort: equals keep their order)
        rows.sort(key=lambda r: _wall(r))
    picked, seen = [], {}
    for row in rows:
        exp, key = row["experiment"], (group(row) if group is not None else row["experiment"])
        if per_experiment is not None and seen.get(key, 0) >= per_experiment:
            continue
        if condition_of(exp, row["condition"]) is None:
            raise ConfigError(
                f"{results_dir / 'runs.csv'}: no condition {row['condition']!r} in the {exp} experiment"
            )
        seen[key] = seen.get(key, 0) + 1
        picked.append(row)
    base = Path(work_dir or tempfile.mkdtemp(prefix="fleet-replay-"))
    work = [
        {
            "condition": condition_of(r["experiment"], r["condition"]),
            "seed": int(r["seed"]),
            "duration": float(durations[r["experiment"]]),
            "transport": "inproc",
            "out": str(base / f"{k:04d}"),
        }
        for k, r in enumerate(picked)
    ]
    if meta.get(
        "warmup"
    ):  # (the throughput experiment's learners started from a warm-up's tables: run it again)
        learners = {w["condition"].name: w["condition"] for w in work if learns(w["condition"])}
        tables = warm_up(
            list(learners.values()),
            float(meta["warmup"]),
            int(meta["warmup_seed"]),
            base / "warmup",
            jobs,
            store=ResultStore(base / "warmup-results"),
            resume=True,
        )
        for w in work:
            if w["condition"].name in tables:
                w["tables"] = tables[w["condition"].name]
    done = [w for w in work if (Path(w["out"]) / "summary.json").exists()]
    results, _ = run_work([w for w in work if w not in done], jobs, label="replay")
    by = {(r["experiment"], r["condition"], r["seed"]): r["summary"]["digest"] for r in results}
    for w in done:
        cond = w["condition"]
        by[(cond.experiment, cond.name, w["seed"])] = json.loads(
            (Path(w["out"]) / "summary.json").read_text()
        )["digest"]
    out = []
    for r in picked:
        got = by[(r["experiment"], r["condition"], int(r["seed"]))]
        out.append(
            {
                "experiment": r["experiment"],
                "condition": r["condition"],
                "seed": int(r["seed"]),
                "digest": r["digest"],
                "replayed": got,
                "match": got == r["digest"],
            }
        )
    return out
