"""Every key expression of one run (docs/protocol.md), and the ids that go into them."""

from __future__ import annotations

from fleet.wire.errors import ConfigError, ProtocolError
from fleet.wire.messages import MAX_AGENT_ID

__all__ = [
    "Keys",
    "MAX_HOSTED",
    "check_run_id",
    "is_host_id",
    "parse_ids",
]


def check_run_id(run: str) -> str:
    """A run id is one key chunk: 1-64 letters, digits, '-' or '_' (no '/', '*', '$', ...)."""
    if (
        not isinstance(run, str)
        or not (1 <= len(run) <= 64)
        or not all(c.isascii() and (c.isalnum() or c in "-_") for c in run)
    ):
        raise ConfigError(f"run id must be 1-64 letters, digits, '-' or '_', got {run!r}")
    return run


def is_host_id(host: object) -> bool:
    """A learner host's id is one key chunk, like a run id."""
    return (
        isinstance(host, str)
        and 1 <= len(host) <= 64
        and all(c.isascii() and (c.isalnum() or c in "-_") for c in host)
    )


class Keys:
    """Every key expression of one run, under ``fleet/<run>/``."""

    def __init__(self, run: str) -> None:
        self.run = check_run_id(run)
        p = self.prefix = f"fleet/{run}"
        self.config = f"{p}/world/config"  # queryable (world): WorldConfig + learner defaults
        self.command = f"{p}/world/command"  # queryable (world): add/remove/resize/pause/resume/stop
        self.events = f"{p}/world/events"  # world -> monitor, every tick
        self.snapshot = f"{p}/world/snapshot"  # world -> viewers, at display rate
        self.done = f"{p}/world/done"  # world -> all, once at the end
        self.cmdlog = f"{p}/world/cmdlog"  # world -> recorders: every command it applied, with its reply
        self.status = f"{p}/monitor/status"  # queryable (monitor)
        self.act_all = f"{p}/agent/*/act"
        self.report_all = f"{p}/agent/*/report"
        self.qtable_all = f"{p}/agent/*/qtable"
        self.alive_world = f"{p}/alive/world"
        self.alive_monitor = f"{p}/alive/monitor"
        # ``alive/agent/<id>`` for a learner with its own process, ``alive/agent/<id>/host/<hid>``
        # for one carried by a learner host: ``**`` matches both
        self.alive_agent_all = f"{p}/alive/agent/**"
        self.host_act_all = f"{p}/host/*/act"
        self.host_report_all = f"{p}/host/*/report"
        self.qtable_request_all = f"{p}/agent/*/qtable/req"
        self.checkpoint_all = f"{p}/agent/*/checkpoint"
        self.advice = f"{p}/mediator/advice"  # mediator -> agents: who goes, who waits in a jam
        self.alive_mediator = f"{p}/alive/mediator"
        self.board = f"{p}/world/board"  # world -> mediator (--allocation mediator): bags and idle carts
        self.assign = f"{p}/mediator/assign"  # mediator -> world: which cart takes which bag
        self.call_all = f"{p}/station/*/call"  # pickup stations -> idle carts: a bag to take
        self.award_all = f"{p}/station/*/award"

    def sense(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/sense"  # world -> agent

    def act(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/act"  # agent -> world

    def report(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/report"  # agent -> monitor

    def qtable(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/qtable"  # agent -> viewers: its Q-table, when asked

    def qtable_request(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/qtable/req"  # viewers -> agent: publish your Q-table

    def checkpoint(self, aid: int) -> str:
        return f"{self.prefix}/agent/{aid}/checkpoint"  # agent -> recorders: its Q-table at each checkpoint

    def cell_intent(self, cx: int, cy: int) -> str:
        return f"{self.prefix}/cell/{int(cx)}/{int(cy)}/intent"  # agent -> agents listening to the cell

    def station_call(self, k: int) -> str:
        return f"{self.prefix}/station/{int(k)}/call"  # pickup station k (its index in the scenario) -> carts

    def station_award(self, k: int) -> str:
        return f"{self.prefix}/station/{int(k)}/award"  # pickup station k -> carts: who got the bag

    def topic(self, key: str) -> str:
        """A key without the run's prefix (``world/events``, ``agent/3/report``): a recording's topic."""
        key = str(key)
        return key[len(self.prefix) + 1 :] if key.startswith(self.prefix + "/") else key

    def alive_agent(self, aid: int, host: str | None = None) -> str:
        if host is not None:
            return f"{self.prefix}/alive/agent/{aid}/host/{host}"
        return f"{self.prefix}/alive/agent/{aid}"

    def host_sense(self, host: str) -> str:
        return f"{self.prefix}/host/{host}/sense"  # world -> learner host: its agents' scans

    def host_act(self, host: str) -> str:
        return f"{self.prefix}/host/{host}/act"  # learner host -> world: its agents' actions

    def host_report(self, host: str) -> str:
        return f"{self.prefix}/host/{host}/report"  # learner host -> monitor: its learners' reports

    def host_of(self, key: str) -> str | None:
        """The host id of ``.../alive/agent/<id>/host/<hid>`` or ``.../host/<hid>/...``; None
        for a key without one; ProtocolError for a malformed one."""
        parts = str(key).split("/")
        try:
            i = parts.index("host", 2)
        except ValueError:
            return None
        if i + 1 >= len(parts) or not is_host_id(parts[i + 1]):
            raise ProtocolError(f"bad host id in key {key!r}")
        return parts[i + 1]

    def agent_id_of(self, key: str) -> int:
        """The id in ``.../agent/<id>/...`` or ``.../alive/agent/<id>``; ProtocolError otherwise."""
        parts = str(key).split("/")
        try:
            i = parts.index("agent", 2)
            text = parts[i + 1]
        except (ValueError, IndexError):
            raise ProtocolError(f"no agent id in key {key!r}") from None
        if not text.isdigit() or len(text) > 10 or int(text) > MAX_AGENT_ID:
            raise ProtocolError(f"bad agent id {text!r} in key {key!r}")
        return int(text)


#: Most agents one learner host may carry.
MAX_HOSTED = 100_000


def parse_ids(text: str) -> list[int]:
    """Agent ids from ``"0-249"``, ``"3"`` or ``"0-9,20,30-39"``: sorted, unique; ConfigError
    says what is wrong."""
    ids: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()):
            raise ConfigError(f"agent ids must look like 0-249 or 0-9,20,30-39, got {text!r}")
        a, b = int(lo), int(hi) if sep else int(lo)
        if a > b:
            raise ConfigError(f"agent id range {part!r} is empty (start above end)")
        if b > MAX_AGENT_ID or b - a + len(ids) >= MAX_HOSTED:
            raise ConfigError(f"agent ids {text!r}: at most {MAX_HOSTED} ids up to {MAX_AGENT_ID}")
        ids.update(range(a, b + 1))
    return sorted(ids)
