"""The learners a learner process carries, and how a tick's batch of scans steps them. Pure.

A learner process carries one agent (an onboard computer: its own ``sense``/``act`` keys) or
many (a learner host: one ``hsense``/``hact`` message per tick for all of them). Either way
each agent has a ``Slot``: its learner, its checkpoint file, the last tick it took, its
checkpoint and report schedule. A host's batch of scans goes through a stepper: the
``ScalarStepper`` here steps each slot's SarsaLearner in id order (pure Python, the lean
default); ``fleet.host.batch.BatchStepper`` steps them together with numpy, bit for bit the
same. Both take a decoded ``hsense`` message and return the ``hact`` fields.
"""

from __future__ import annotations

from pathlib import Path

from fleet.agent.learner import SarsaLearner
from fleet.agent.qtable import QTable
from fleet.wire.messages import TickFollower, f64_list


class Slot:
    """One agent's learner in this process."""

    __slots__ = ("id", "learner", "checkpoint", "follow", "next_ckpt", "last_report", "report_pub", "q_pub",
                 "ck_pub")

    def __init__(self, aid: int, learner: SarsaLearner, checkpoint: Path, jump: int = 12) -> None:
        self.id = aid
        self.learner = learner
        self.checkpoint = checkpoint
        self.follow = TickFollower(jump)  # which of the world's ticks this learner takes
        self.next_ckpt = 0       # steps at which it checkpoints next
        self.last_report = 0.0   # monotonic time of its last report
        self.report_pub = None
        self.q_pub = None
        self.ck_pub = None

    @property
    def last_tick(self) -> int:
        """The last tick this learner took (-1: none yet)."""
        return self.follow.last


class ScalarStepper:
    """Steps the slots' own learners one by one, in the order of the message."""

    name = "scalar"

    def __init__(self, slots: dict[int, Slot], second_sensor: bool = False) -> None:
        self.slots = slots
        self.second_sensor = second_sensor  # each scan comes with its count of obstacles (``o``)

    def step(self, m: dict) -> tuple[list, list, list, list, int]:
        """One ``hsense`` message: returns (ids, actions, rewards, states, rejected), the agents
        not carried here or with a tick that is not fresh for them being rejected."""
        t, e, slots = m["t"], m.get("e"), self.slots
        fb, fd = f64_list(m["b"]).tolist(), f64_list(m["d"]).tolist()
        ids, acts, rewards, states = [], [], [], []
        rejected = at = 0
        obs = m.get("o") if self.second_sensor else None
        if self.second_sensor and obs is None:
            return ids, acts, rewards, states, len(m["ids"])  # the second sensor's counts are missing
        for k, (aid, n) in enumerate(zip(m["ids"], m["n"])):
            b, d = fb[at:at + n], fd[at:at + n]
            at += n
            slot = slots.get(aid)
            if slot is None or not slot.follow.take(t, e):
                rejected += 1  # not ours, or a tick this learner does not take (TickFollower)
                continue
            dec = slot.learner.step(b, d) if obs is None else slot.learner.step(b, d, obs[k])
            ids.append(aid)
            acts.append(dec.action)
            rewards.append(dec.reward)
            states.append(dec.state)
        return ids, acts, rewards, states, rejected

    def table(self, slot: Slot) -> QTable:
        """A consistent copy of the slot's table (each list copy is atomic under the GIL)."""
        q = slot.learner.q
        return QTable(q.n_states, q.q[:], q.visits[:])

    def digest(self, slot: Slot) -> tuple[bytes, int]:
        q = slot.learner.q
        return q.digest(), q.coverage()

    def steps(self, slot: Slot) -> int:
        return slot.learner.steps
