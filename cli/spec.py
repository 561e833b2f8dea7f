"""A run's full specification: plain data shared by both transports (no numpy)."""

from __future__ import annotations

import dataclasses
import re
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from agent.learner import LearnerConfig
from world.config import WorldConfig
from world.errors import ConfigError

CLOCKS = ("realtime", "lockstep")
TRANSPORTS = ("zenoh", "inproc")
_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def new_run_id() -> str:
    return secrets.token_hex(3)


def check_run_id(run: str) -> str:
    if not _RUN_ID.match(run or ""):
        raise ConfigError(f"run id must be 1-64 letters, digits, '-' or '_', got {run!r}")
    return run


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

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / self.run

    @property
    def total_ticks(self) -> int | None:
        if self.duration is None:
            return None
        return max(1, int(round(self.duration * self.world.tick_rate)))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["out"] = str(self.out_dir)
        d["qtables_in"] = None if self.qtables_in is None else str(self.qtables_in)
        return d
