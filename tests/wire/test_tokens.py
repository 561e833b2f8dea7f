"""Who speaks for an agent (wire/tokens.py): the first carrier, standby carriers, admission."""

from fleet.wire.tokens import MAX_STANDBY, Carriers


def test_the_first_carrier_owns_the_agent_and_others_wait():
    c = Carriers()
    assert c.token(0, "h1", True) == [(0, True, "h1")]
    assert c.token(0, "h2", True) == [] and c.carrier_of(0) == "h1" and c.rejected == 1
    assert c.hosted_by("h1") == {0} and c.hosted_by("h2") == set()
    assert c.token(0, "h2", False) == []  # a standby's end: nothing
    assert c.token(0, "h1", False) == [(0, False, "h1")] and c.alive() == set()


def test_standby_carriers_are_bounded():
    c = Carriers()
    c.token(1, None, True)
    for k in range(50):
        c.token(1, f"x{k}", True)
    assert len(c._standby[1]) == MAX_STANDBY and c.rejected == 50


def test_an_agent_not_admitted_never_gets_in():
    c = Carriers(admit=lambda aid: aid < 10)
    assert c.token(10, None, True) == [] and c.token(10, None, False) == [] and c.alive() == set()
    assert c.rejected == 1
