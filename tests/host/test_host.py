"""The learner host's pure parts: agent id ranges."""

import pytest
from fleet.host.node import parse_ids
from fleet.wire.errors import ConfigError


@pytest.mark.parametrize("text,ids", [("3", [3]), ("0-4", [0, 1, 2, 3, 4]), ("0-1,5,3-4", [0, 1, 3, 4, 5]),
                                      ("2-2,2", [2])])
def test_parse_ids(text, ids):
    assert parse_ids(text) == ids


@pytest.mark.parametrize("text", ["", "a", "5-2", "-3", "1-", "1,,2", "0-99999999999", "0-200000"])
def test_bad_ids_are_refused(text):
    with pytest.raises(ConfigError):
        parse_ids(text)
