"""Who may use the dashboard (monitor/dashboard.py): the rules, without a server."""

import pytest

from fleet.monitor.dashboard import _number, check_access, is_loopback
from fleet.wire.errors import ConfigError


def test_a_dashboard_that_takes_commands_needs_a_token():
    check_access("127.0.0.1", "x" * 16, read_only=False)
    with pytest.raises(ConfigError, match="needs a token"):
        check_access("127.0.0.1", None, read_only=False)
    with pytest.raises(ConfigError, match="at least 16"):
        check_access("127.0.0.1", "short", read_only=False)


def test_open_read_only_viewing_is_for_loopback_only():
    check_access("127.0.0.1", None, read_only=True)
    check_access("::1", None, read_only=True)
    with pytest.raises(ConfigError, match="needs a token"):
        check_access("0.0.0.0", None, read_only=True)
    check_access("0.0.0.0", "y" * 20, read_only=True)
    assert is_loopback("localhost") and not is_loopback("10.0.0.5") and not is_loopback("example.org")


@pytest.mark.parametrize("typ,v", [(int, 1e999), (int, -1), (int, 2.5), (float, float("nan")), (float, 1e30),
                                   (int, True), (float, "x")])
def test_command_values_from_a_page_are_finite_and_sane(typ, v):
    # issue 13, item 6: an id of 1e999 raised an OverflowError that nobody caught
    with pytest.raises((ValueError, TypeError, OverflowError)):
        _number(typ, v)
    assert _number(int, 3.0) == 3 and _number(float, "2.5") == 2.5
