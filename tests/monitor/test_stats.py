"""Mean, standard deviation and the 95% t interval over repeats."""

import math

import pytest

from fleet.monitor.stats import interval_text, summarize, t95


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


def test_a_t_interval_worked_by_hand_and_how_each_report_prints_it():
    from fleet.monitor.stats import bounds_text, ci_text, mean_std_text

    s = summarize([10.0, 12.0, 14.0])  # mean 12, std 2, t(2) = 4.303: half 4.303 * 2 / sqrt(3) = 4.969
    assert (s["n"], s["mean"], s["std"]) == (3, 12.0, 2.0)
    assert s["lo"] == pytest.approx(7.03133, abs=1e-5) and s["hi"] == pytest.approx(16.96867, abs=1e-5)
    assert ci_text(s) == "12.000 [7.031, 16.969]" and ci_text(s, 1) == "12.0 [7.0, 17.0]"
    assert bounds_text(s) == "[7.0, 17.0]" and mean_std_text(s) == "12.0 ± 2.0"
    assert interval_text(s) == "12 [7.03, 17]" and interval_text(s, 4, 1000.0) == "12 [7.031, 16.97]"
    assert ci_text(summarize([])) == bounds_text(None) == "n/a"


def test_a_paired_comparison_takes_the_seeds_both_ran_in_order_and_skips_none():
    from fleet.monitor.stats import change_text, paired, ratio_text

    a = {3: 6.0, 1: 2.0, 2: 3.0, 9: 1.0}
    b = {1: 1.0, 2: 0.0, 3: 2.0, 4: 5.0}
    r = paired(a, b, lambda x, y: x / y if y else None)  # seeds 1 and 3 (seed 2: no ratio)
    assert r == summarize([2.0, 3.0])
    assert ratio_text(r) == f"2.50x [{r['lo']:.2f}, {r['hi']:.2f}]"
    assert change_text(summarize([-20.0, -30.0, -25.0])).startswith("-25% [")
    assert paired({}, b, lambda x, y: x - y)["n"] == 0


def test_the_bootstrap_is_reproducible_from_its_seed_and_resamples_as_often_as_told():
    import random

    from fleet.monitor.stats import BOOTSTRAP, bootstrap, percentile_bounds

    assert BOOTSTRAP == 2000  # the one count of every report
    picks = bootstrap(5, tuple)
    assert len(picks) == BOOTSTRAP and all(len(p) == 5 and set(p) <= set(range(5)) for p in picks)
    assert bootstrap(5, tuple) == picks  # the same stream: the same figures twice
    assert bootstrap(5, tuple, seed=1) != picks
    assert len(bootstrap(5, tuple, resamples=37)) == 37
    assert bootstrap(5, tuple, resamples=37) == picks[:37]  # fewer resamples: the first of the same
    rng = random.Random(0)  # the stream, drawn by hand
    assert picks[0] == tuple(rng.randrange(5) for _ in range(5))
    assert bootstrap(0, tuple) == [] and bootstrap(3, tuple, resamples=0) == []
    means = bootstrap(4, lambda p: sum([1.0, 2.0, 3.0, 10.0][i] for i in p) / 4)
    lo, hi = percentile_bounds(means)
    assert 1.0 <= lo < 4.0 < hi <= 10.0
    assert percentile_bounds(list(range(40))) == (1, 39) and percentile_bounds([5]) == (5, 5)
    with pytest.raises(ValueError):
        percentile_bounds([])
