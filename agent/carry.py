"""The learners a learner process carries, and how a tick's scans step them. Pure.

A learner process carries one agent (an onboard computer: its own ``sense``/``act`` keys) or
many (a learner host: one ``hsense``/``hact`` message per tick for all of them); the
in-process runner and ``fleet/Cart-v0`` carry every agent of a run. Each agent of a learner
process has a ``Slot``: its learner, its checkpoint file, the last tick it took, its
checkpoint and report schedule.

Many learners are stepped by a **stepper** on flat scans (``counts[k]`` entries of ``fb``/
``fd`` per agent): ``ScalarStepper`` here steps each learner in the order given (pure
Python, the lean default); ``fleet.host.batch.BatchStepper`` steps them together with numpy,
bit for bit the same (``fleet.host.batch.stepper_of`` picks one). Both answer
``step(ids, counts, fb, fd, n_obstacles)`` with (actions, rewards, states) and read one
learner's ``table``, ``digest`` and ``steps`` by id.

Every transport turns a learner's action into the applied one through
``fleet.agent.negotiation.decide``: the mediator's advice, then negotiation.
"""

from __future__ import annotations

from pathlib import Path

from fleet.agent.protocol import Learner
from fleet.agent.qtable import QTable
from fleet.wire.messages import f64_list
from fleet.wire.ticks import TickFollower, take_all

__all__ = [
    "HostFeed",
    "ScalarStepper",
    "Slot",
]


class Slot:
    """One agent's learner in a learner process."""

    __slots__ = (
        "id",
        "learner",
        "checkpoint",
        "follow",
        "next_ckpt",
        "last_report",
        "report_pub",
        "q_pub",
        "ck_pub",
    )

    def __init__(self, aid: int, learner: Learner, checkpoint: Path, jump: int = 12) -> None:
        self.id = aid
        self.learner = learner
        self.checkpoint = checkpoint
        self.follow = TickFollower(jump)  # which of the world's ticks this learner takes
        self.next_ckpt = 0  # steps at which it checkpoints next
        self.last_report = 0.0  # monotonic time of its last report
        self.report_pub = None
        self.q_pub = None
        self.ck_pub = None

    @property
    def last_tick(self) -> int:
        """The last tick this learner took (-1: none yet)."""
        return self.follow.last


class HostFeed:
    """Which scans of a learner host's ``hsense`` messages its learners take (each learner's
    TickFollower, in the order of the message); a tick with the same deciders as the last
    one (most of them) looks nothing up again."""

    def __init__(self, slots: dict[int, Slot]) -> None:
        self.follows = {aid: slot.follow for aid, slot in slots.items()}
        self._ids, self._followers = None, []

    def fresh(self, m: dict) -> list[bool]:
        """For each scan of ``m``: whether its learner is carried here and takes the tick."""
        ids = m["ids"]
        if ids != self._ids:
            self._ids, self._followers = list(ids), list(map(self.follows.get, ids))
        return take_all(self._followers, m["t"], m.get("e"))


class ScalarStepper:
    """Steps its learners one by one, in the order of the ids given."""

    name = "scalar"

    def __init__(self, learners: dict[int, Learner], second_sensor: bool = False) -> None:
        self.learners = learners
        # each scan comes with its count of obstacles
        self.second_sensor = second_sensor
        # each learner's bound ``step``, looked up once
        self._steps: dict = {}

    def scans(self, m: dict, ok: list[bool]) -> tuple:
        """The scans of an ``hsense`` message that ``ok`` keeps, flat: (ids, counts, fb, fd,
        n_obstacles or None)."""
        ids, n = m["ids"], m["n"]
        fb, fd = f64_list(m["b"]).tolist(), f64_list(m["d"]).tolist()
        obs = m.get("o") if self.second_sensor else None
        if all(ok):
            return ids, n, fb, fd, obs
        kb, kd, at = [], [], 0
        for good, c in zip(ok, n):
            if good:
                kb += fb[at : at + c]
                kd += fd[at : at + c]
            at += c
        pick = [k for k, good in enumerate(ok) if good]
        return (
            [ids[k] for k in pick],
            [n[k] for k in pick],
            kb,
            kd,
            None if obs is None else [obs[k] for k in pick],
        )

    def step(
        self, ids: list, counts, fb, fd, n_obstacles=None, goals=None, predicted=None, jobs=None, bumps=None
    ) -> tuple[list, list, list]:
        """One step of the learners ``ids`` (distinct) on their flat scans; ``n_obstacles`` (per
        scan, the second sensor's count of obstacles listed first) for learners that use it;
        ``goals`` (per scan, its cart's goal reading) for learners that read it, and ``jobs``
        (its task) for those with a delivery reward; ``predicted`` (per scan, the neighbours'
        expected positions: ``--intents-ahead``); ``bumps`` (per scan, whether the world
        cancelled its cart's last move: ``contact = "block"``), each such learner's ``bumped``
        called before its step. Each learner's ``step`` gets its arguments
        here: this is where every transport's input becomes what a learner sees. Returns (actions, rewards,
        states) in the order of ``ids``."""
        learners = self.learners
        counts, fb, fd = _listed(counts), _listed(fb), _listed(fd)
        obs = _listed(n_obstacles) if n_obstacles is not None and self.second_sensor else None
        acts, rewards, states = [], [], []
        at = 0
        if bumps is not None:  # (a contact's reward, before the next decision)
            for aid, bumped in zip(ids, bumps):
                if bumped:
                    learners[aid].bumped()
        if obs is None and goals is None and jobs is None and predicted is None:
            # (the paper's learners: a scan each, nothing else)
            steps = self._steps
            for aid, n in zip(ids, counts):
                step = steps.get(aid)
                if step is None:
                    step = steps[aid] = learners[aid].step
                a, r, s, _ = step(fb[at : at + n], fd[at : at + n])
                at += n
                acts.append(a)
                rewards.append(r)
                states.append(s)
            return acts, rewards, states
        none = (None,) * len(ids)
        per_scan = zip(
            ids,
            counts,
            none if obs is None else obs,
            none if goals is None else goals,
            none if jobs is None else jobs,
            none if predicted is None else predicted,
        )
        for aid, n, o, g, j, p in per_scan:
            a, r, s, _ = learners[aid].step(fb[at : at + n], fd[at : at + n], o, g, p, j)
            at += n
            acts.append(a)
            rewards.append(r)
            states.append(s)
        return acts, rewards, states

    def table(self, aid: int) -> QTable:
        """A consistent copy of learner ``aid``'s table (each list copy is atomic under the GIL)."""
        q = self.learners[aid].q
        return QTable(q.n_states, q.q[:], q.visits[:])

    def digest(self, aid: int) -> tuple[bytes, int]:
        q = self.learners[aid].q
        return q.digest(), q.coverage()

    def steps(self, aid: int) -> int:
        return self.learners[aid].steps


def _listed(v):
    """``v`` as a list (numpy's arrays and array.array have ``tolist``)."""
    return v if isinstance(v, list) else v.tolist()
