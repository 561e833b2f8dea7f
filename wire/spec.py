"""A run's full specification: plain data shared by both transports (no numpy)."""

from __future__ import annotations

import dataclasses
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from fleet.wire.errors import ConfigError
from fleet.wire.keys import check_run_id
from fleet.wire.learner_config import LearnerConfig
from fleet.wire.world_config import WorldConfig

CLOCKS = ("realtime", "lockstep")
TRANSPORTS = ("zenoh", "inproc")


def new_run_id() -> str:
    return secrets.token_hex(3)


@dataclass(frozen=True)
class RunSpec:
    """Everything `fleet run` was asked to do."""

    world: WorldConfig = field(default_factory=WorldConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    run: str = field(default_factory=new_run_id)
    duration: float | None = None     # simulated seconds; None: until stopped
    clock: str = "realtime"
    transport: str = "zenoh"
    out: Path | None = None
    qtables_in: Path | None = None    # start learners from these saved tables
    checkpoint_every: int = 1250      # ticks between Q-table checkpoints (10 s at 125 Hz)

    def __post_init__(self) -> None:
        check_run_id(self.run)
        if self.clock not in CLOCKS:
            raise ConfigError(f"clock must be one of {', '.join(CLOCKS)}, got {self.clock!r}")
        if self.transport not in TRANSPORTS:
            raise ConfigError(f"transport must be one of {', '.join(TRANSPORTS)}, got {self.transport!r}")
        if self.duration is not None and not (self.duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {self.duration!r}")
        if self.checkpoint_every < 1:
            raise ConfigError(f"checkpoint interval must be at least 1 tick, got {self.checkpoint_every}")
        if self.learner.wait_enabled != self.world.wait_enabled:
            raise ConfigError("learner and world disagree on whether Wait is enabled")
        if self.qtables_in is not None and not Path(self.qtables_in).is_dir():
            raise ConfigError(f"Q-table directory {str(self.qtables_in)!r} does not exist")

    def check_out_free(self) -> None:
        """Refuse an output directory that already holds a run (never mix two runs' files)."""
        d = self.out_dir
        for name in ("summary.json", "series.csv", "qtables"):
            if (d / name).exists():
                raise ConfigError(f"output directory {str(d)!r} already holds a run ({name}); "
                                  "choose another --out or remove it")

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
    from fleet.wire.world_config import WorldConfig as _W

    try:
        learner = LearnerConfig(**d["learner"])
        world = _W.from_dict(d["world"])
        return RunSpec(
            world=world, learner=learner, run=d["run"], duration=d.get("duration"),
            clock=d.get("clock", "realtime"), transport=d.get("transport", "zenoh"),
            out=Path(d["out"]) if d.get("out") else None,
            qtables_in=Path(d["qtables_in"]) if d.get("qtables_in") else None,
            checkpoint_every=int(d.get("checkpoint_every", 1250)),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"bad run specification: {e!r}") from None
