"""The learner host's pure parts: agent id ranges, and its numpy stepper against the scalar one."""

import pytest

from fleet.wire.errors import ConfigError
from fleet.wire.keys import parse_ids


@pytest.mark.parametrize(
    "text,ids", [("3", [3]), ("0-4", [0, 1, 2, 3, 4]), ("0-1,5,3-4", [0, 1, 3, 4, 5]), ("2-2,2", [2])]
)
def test_parse_ids(text, ids):
    assert parse_ids(text) == ids


@pytest.mark.parametrize("text", ["", "a", "5-2", "-3", "1-", "1,,2", "0-99999999999", "0-200000"])
def test_bad_ids_are_refused(text):
    with pytest.raises(ConfigError):
        parse_ids(text)


def _host(config, n, world, batch):
    """A learner host's feed and stepper for agents 0..n-1, as ``LearnerNode`` builds them."""
    from pathlib import Path

    from fleet.agent.carry import HostFeed, Slot
    from fleet.agent.learner import build_learner
    from fleet.host.node import stepper_for

    slots = {
        aid: Slot(aid, build_learner(world, config, aid), Path(f"agent-{aid}.qtable")) for aid in range(n)
    }
    stepper = stepper_for(batch)(config, {aid: s.learner for aid, s in slots.items()}, world)
    return HostFeed(slots), stepper


def _answer(feed, stepper, m):
    """What a host answers to ``m``: (ids, actions, rewards, states, rejected)."""
    ok = feed.fresh(m)
    ids, counts, fb, fd, obs = stepper.scans(m, ok)
    acts, rewards, states = stepper.step(ids, counts, fb, fd, obs)
    return list(ids), acts, rewards, states, ok.count(False)


@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_the_batch_stepper_answers_a_host_message_as_the_scalar_one(approach):
    # the same hsense messages through both steppers: the same hact fields, rejections and tables
    import random

    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.messages import decode, encode, f64_bytes
    from fleet.wire.world_config import WorldConfig

    world, config = WorldConfig().to_dict(), LearnerConfig(approach=approach)
    scalar, batch = _host(config, 40, world, "off"), _host(config, 40, world, "on")
    assert (scalar[1].name, batch[1].name) == ("scalar", "batch (numpy)")
    rng = random.Random(3)
    ids = []
    rejected = 0
    for t in range(60):
        if t % 3 != 1 or t == 31:  # every third tick, the same deciders again
            ids = sorted(rng.sample(range(45), 30))  # 40-44 are not carried: rejected
        ids = list(ids)  # (a fresh list, as decoded)
        if t == 30:
            ids = ids + [ids[0]]  # a repeat within a tick: its second is stale
        n = [rng.choice([0, 1, 3]) for _ in ids]
        b = [rng.uniform(0, 360) for _ in range(sum(n))]
        d = [rng.choice([0.0, 5.0, rng.uniform(0, 99)]) for _ in range(sum(n))]
        m = decode(
            "hsense", encode("hsense", t=t, ids=ids, n=n, b=f64_bytes(b), d=f64_bytes(d), f=[0] * len(ids))
        )
        got = _answer(*scalar, m)
        assert got == _answer(*batch, m)
        rejected += got[4]
    assert rejected > 60  # (the test exercises the rejected path)
    for aid in range(40):
        a, b = scalar[1], batch[1]
        assert a.table(aid).q == b.table(aid).q and a.digest(aid) == b.digest(aid)
        assert a.steps(aid) == b.steps(aid) > 0


@pytest.mark.filterwarnings(
    "ignore:overflow encountered:RuntimeWarning"
)  # a huge offset's square: inf, not kept
@pytest.mark.parametrize("approach", ["angle-distance", "cardinal"])
def test_huge_finite_scans_are_taken_and_clamped_alike(approach):
    # hsense's flat scans are checked finite from their exponent bits, so values near 1e308
    # (which a sum would have refused) reach the learners: both steppers take them, clamp them
    # to their states and answer the same, with finite tables
    import math

    from fleet.wire.learner_config import LearnerConfig
    from fleet.wire.messages import decode, encode, f64_bytes
    from fleet.wire.world_config import WorldConfig

    world, config = WorldConfig().to_dict(), LearnerConfig(approach=approach)
    scalar, batch = _host(config, 40, world, "off"), _host(config, 40, world, "on")
    big = 1.7976931348623157e308
    scans = [([big], [5.0]), ([10.0], [big]), ([-big, big], [-big, 1e300]), ([359.0], [15.0])]
    for t in range(12):
        ids = list(range(40))
        n, b, d = [], [], []
        for k in ids:
            sb, sd = scans[(k + t) % len(scans)]
            n.append(len(sb))
            b += sb
            d += sd
        m = decode("hsense", encode("hsense", t=t, ids=ids, n=n, b=f64_bytes(b), d=f64_bytes(d), f=[0] * 40))
        assert _answer(*scalar, m) == _answer(*batch, m)
    for aid in range(40):
        q = batch[1].table(aid).q
        assert scalar[1].table(aid).q == q and all(map(math.isfinite, q))


def test_a_host_s_batch_mode_is_checked():
    from fleet.host.node import stepper_for

    with pytest.raises(ConfigError, match="auto, on or off"):
        stepper_for("sometimes")
