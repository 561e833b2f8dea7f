"""A run's full specification: plain data shared by both transports (no numpy)."""

from __future__ import annotations

import dataclasses
import math
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from fleet.wire.errors import ConfigError
from fleet.wire.keys import check_run_id
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.world_config import WorldConfig

__all__ = [
    "CLOCKS",
    "MAX_DURATION",
    "RunSpec",
    "TRANSPORTS",
    "check_writable_dir",
    "new_run_id",
    "spec_from_dict",
]

CLOCKS = ("realtime", "lockstep")
#: The longest run, simulated seconds: a year.
MAX_DURATION = 365 * 24 * 3600.0
TRANSPORTS = ("zenoh", "inproc")


def new_run_id() -> str:
    return secrets.token_hex(3)


@dataclass(frozen=True)
class RunSpec:
    """Everything `fleet run` was asked to do."""

    world: WorldConfig = field(default_factory=WorldConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    run: str = field(default_factory=new_run_id)
    duration: float | None = None  # simulated seconds; None: until stopped
    clock: str = "realtime"
    transport: str = "zenoh"
    out: Path | None = None
    qtables_in: Path | None = None  # start learners from these saved tables
    checkpoint_every: int = 1250  # ticks between Q-table checkpoints (10 s at 125 Hz)

    def __post_init__(self) -> None:
        check_run_id(self.run)
        if self.learner.second_sensor and not self.world.second_sensor:
            raise ConfigError("the learners' second sensor needs the world's (WorldConfig.second_sensor)")
        if self.learner.negotiate and not self.world.odometry:
            raise ConfigError("negotiation needs each agent's odometry (WorldConfig.odometry)")
        if self.clock not in CLOCKS:
            raise ConfigError(f"clock must be one of {', '.join(CLOCKS)}, got {self.clock!r}")
        if self.transport not in TRANSPORTS:
            raise ConfigError(f"transport must be one of {', '.join(TRANSPORTS)}, got {self.transport!r}")
        if self.duration is not None and not (
            isinstance(self.duration, (int, float))
            and math.isfinite(self.duration)
            and 0 < self.duration <= MAX_DURATION
        ):
            raise ConfigError(
                f"duration must be a number of seconds in (0, {MAX_DURATION:g}], got {self.duration!r}"
            )
        if not isinstance(self.checkpoint_every, int) or not 1 <= self.checkpoint_every <= 2**31:
            raise ConfigError(f"checkpoint interval must be 1 to 2^31 ticks, got {self.checkpoint_every}")
        if self.learner.wait_enabled != self.world.wait_enabled:
            raise ConfigError("learner and world disagree on whether Wait is enabled")
        if self.qtables_in is not None and not Path(self.qtables_in).is_dir():
            raise ConfigError(f"Q-table directory {str(self.qtables_in)!r} does not exist")

    def check_out_free(self) -> None:
        """Refuse an output directory that already holds a run (never mix two runs' files), or
        one that cannot be written (a file, a path under a file, /proc, /dev/null, no permission):
        ConfigError, before anything starts."""
        d = self.out_dir
        for name in ("summary.json", "series.csv", "qtables"):
            if (d / name).exists():
                raise ConfigError(
                    f"output directory {str(d)!r} already holds a run ({name}); "
                    "choose another --out or remove it"
                )
        check_writable_dir(d, "output directory")

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / self.run

    @property
    def total_ticks(self) -> int | None:
        if self.duration is None:
            return None
        return max(1, int(round(self.duration * self.world.tick_rate)))

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["world"] = self.world.to_dict()
        d["learner"] = self.learner.to_dict()
        d["out"] = str(self.out_dir)
        d["qtables_in"] = None if self.qtables_in is None else str(self.qtables_in)
        return d


def spec_from_dict(d: dict) -> RunSpec:
    """Rebuild a RunSpec from ``RunSpec.to_dict()`` output (config.json); ConfigError if bad."""
    from fleet.wire.world_config import WorldConfig as _W  # lazy: kept off the lean agent process

    try:
        learner = LearnerConfig(**d["learner"])
        world = _W.from_dict(d["world"])
        return RunSpec(
            world=world,
            learner=learner,
            run=d["run"],
            duration=d.get("duration"),
            clock=d.get("clock", "realtime"),
            transport=d.get("transport", "zenoh"),
            out=Path(d["out"]) if d.get("out") else None,
            qtables_in=Path(d["qtables_in"]) if d.get("qtables_in") else None,
            checkpoint_every=int(d.get("checkpoint_every", 1250)),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"bad run specification: {e!r}") from None


def check_writable_dir(d: Path, what: str) -> None:
    """Create directory ``d`` if need be and prove a file can be written in it; ConfigError
    with one line otherwise."""
    import os  # lazy: kept off the lean agent process

    d = Path(d)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"{what} {str(d)!r} is not a directory")
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".fleet-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"{what} {str(d)!r} cannot be written: {e.strerror or e}") from None
