"""Mean, standard deviation and the 95% t interval over repeats."""

import math

import pytest

from fleet.monitor.stats import summarize, t95


def test_worked_example():
    s = summarize([1.0, 2.0, 3.0, 4.0])
    assert s["n"] == 4 and s["mean"] == 2.5
    assert s["std"] == pytest.approx(math.sqrt(5 / 3))
    half = 3.182 * math.sqrt(5 / 3) / 2  # t(3) = 3.182
    assert (s["lo"], s["hi"]) == pytest.approx((2.5 - half, 2.5 + half))


def test_edge_cases():
    assert summarize([])["mean"] is None
    one = summarize([7.0])
    assert one["mean"] == 7.0 and one["std"] == 0.0 and one["lo"] == one["hi"] == 7.0


def test_t_values_are_conservative_between_table_rows():
    assert t95(9) == 2.262
    assert t95(21) == t95(20) == 2.086  # between 20 and 25: the wider of the two
    assert t95(1000) == 1.96


def test_intervals_read_as_reports_print_them():
    from fleet.monitor.stats import interval_text, number_text

    assert (
        number_text(18703.4) == "18,703"
        and number_text(0.08831) == "0.0883"
        and number_text(2.5, 3, 1000) == "2.5"
    )
    assert interval_text(summarize([1.0, 2.0, 3.0])) == "2 [0, 4.48]"  # (counts: floored at 0)
    assert interval_text(summarize([-1.0, 2.0, 5.0])) == "2 [-5.45, 9.45]"  # (may be negative: as it is)
    assert interval_text(summarize([7.0])) == "7" and interval_text(summarize([])) == "-"


def test_the_interval_of_counts_cannot_go_below_zero():
    from fleet.monitor.stats import summarize

    s = summarize([100.0, 5800.0])  # two skewed counts: the t interval reaches far below 0
    assert s["lo"] == 0.0 and s["hi"] > s["mean"] > 0
    d = summarize([-3.0, 2.0, 1.0])  # differences may be negative: no floor
    assert d["lo"] < 0
