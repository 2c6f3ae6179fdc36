"""The report's statistics over seeds (issue 35, item 4): bootstrap intervals, the interquartile mean and the
intervals' overlap, against values worked out by hand and against scipy called directly."""

import numpy as np
import pytest
from scipy import stats

from bresa_agent.experiments.seed_stats import (
    BCA,
    DEGENERATE,
    NO_SEED,
    ONE_SEED,
    PERCENTILE,
    Interval,
    bootstrap_interval,
    describe,
    describe_ratio,
    iqm,
    mean_interval,
    overlap,
    overlap_text,
    ratio_interval,
    success_violation_ratio,
)

TWELVE = [3, 1, 4, 1, 5, 9, 2, 6, 5, 3, 5, 8]


def test_the_interquartile_mean_is_the_middle_half_of_the_seeds():
    # sorted 1 1 2 | 3 3 4 5 5 5 | 6 8 9: three cut from each end of twelve
    assert iqm(TWELVE) == pytest.approx((3 + 3 + 4 + 5 + 5 + 5) / 6)
    assert iqm([0, 0, 1, 2, 3, 4, 100, 100]) == pytest.approx(2.5)  # two from each end of eight
    assert iqm([0, 93, 0]) == pytest.approx(31.0)  # below four seeds nothing is cut: the mean
    assert iqm([7]) == 7.0 and iqm([]) is None
    assert iqm([0, 0, 0, 93, 93, 93, 1, 2]) == pytest.approx((0 + 1 + 2 + 93) / 4)  # robust to the outer quarters


def test_the_mean_interval_is_scipys_bootstrap_seeded():
    got = mean_interval(TWELVE)
    want = stats.bootstrap((np.array(TWELVE, float),), np.mean, rng=np.random.default_rng(0)).confidence_interval
    assert (got.low, got.high, got.seeds, got.method) == (want.low, want.high, 12, BCA)
    assert got.low < np.mean(TWELVE) < got.high and min(TWELVE) < got.low and got.high < max(TWELVE)
    assert mean_interval(TWELVE) == got  # the same results, the same report
    assert mean_interval(TWELVE, seed=1) != got  # (the seed is what fixes it)
    assert mean_interval(TWELVE, confidence=0.5).high - mean_interval(TWELVE, confidence=0.5).low < got.high - got.low
    # two seeds: every resample's mean is a, (a+b)/2 or b, so the interval is the two seeds' span
    two = mean_interval([1.0, 2.0])
    assert (two.low, two.high) == (1.0, 2.0)


def test_the_interval_covers_the_mean_about_as_often_as_it_says():
    rng = np.random.default_rng(7)
    inside = 0
    for _ in range(200):
        interval = mean_interval(rng.normal(10.0, 3.0, 12), resamples=2000, seed=int(rng.integers(1 << 30)))
        inside += interval.low <= 10.0 <= interval.high
    assert 0.85 <= inside / 200 <= 0.99  # (BCa at 12 seeds covers a little under 95%)


def test_small_and_degenerate_cases_are_said_as_they_are():
    assert mean_interval([]) == Interval(None, None, 0, NO_SEED) and mean_interval([]).text() == "-"
    one = mean_interval([42.0])
    assert one == Interval(None, None, 1, ONE_SEED) and one.text() == "none (1 seed)"
    same = mean_interval([5, 5, 5])
    assert same == Interval(5.0, 5.0, 3, DEGENERATE) and same.text() == "[5.00, 5.00] degenerate"
    # every resample's ratio the same (successes equal, mean violations never above the floor of 1)
    assert ratio_interval([5, 5, 5], [0, 1, 0]) == Interval(5.0, 5.0, 3, DEGENERATE)
    # BCa's acceleration is 0/0 (both leave-one-out ratios are 1) while the resamples differ: the percentile
    # interval of the same resamples, {1, 1, 4/3}
    fallback = ratio_interval([1, 3], [0, 3])
    assert fallback.method == PERCENTILE and (fallback.low, fallback.high) == pytest.approx((1.0, 4 / 3))
    with pytest.raises(ValueError, match="one value per seed"):
        bootstrap_interval(([1, 2, 3], [1, 2]), success_violation_ratio)


def test_the_ratio_interval_resamples_seeds_as_pairs():
    s, v = np.array([60, 70, 10, 90, 55.0]), np.array([1, 0, 2, 1, 0.0])
    got = ratio_interval(s, v)
    want = stats.bootstrap(
        (s, v), success_violation_ratio, paired=True, vectorized=True, rng=np.random.default_rng(0)
    ).confidence_interval
    assert (got.low, got.high) == (want.low, want.high)
    assert success_violation_ratio(s, v) == pytest.approx(57.0)  # 57 / max(0.8, 1)
    assert got.low < 57.0 <= got.high <= 90.0
    # resampled apart, the pairs would mix; as pairs a seed's successes stay with its violations: the seeds
    # with most successes have most violations here, so the ratio barely moves
    s, v = np.array([10, 21, 29, 40.0]), np.array([1, 2, 3, 4.0])
    paired = ratio_interval(s, v)
    assert 9.5 < paired.low < 10.0 < paired.high < 10.5


def test_describe_gives_the_reports_cells():
    fig = describe([200, 100])
    assert (fig.mean, fig.std, fig.iqm) == (150.0, 50.0, 150.0) and fig.interval.text() == "[100.00, 200.00]"
    assert describe([]).mean is None and describe([]).interval.method == NO_SEED
    r = describe_ratio([0, 0, 0, 0, 12], [4, 4, 4, 4, 4])
    assert r.mean == pytest.approx(2.4 / 4) and r.iqm == pytest.approx(0.0) and r.std is None
    d = describe([0, 0, 93]).as_dict()
    assert d["mean"] == 31.0 and d["ci95"]["seeds"] == 3 and d["ci95"]["method"] == BCA


def test_overlap_of_closed_intervals():
    a, b = Interval(0.0, 1.0, 12, BCA), Interval(1.0, 2.0, 12, BCA)
    assert overlap(a, b) is True and overlap(b, a) is True and overlap_text(a, b) == "yes"
    c = Interval(1.01, 2.0, 12, BCA)
    assert overlap(a, c) is False and overlap_text(c, a) == "no"
    assert overlap(Interval(0.0, 5.0, 12, BCA), Interval(1.0, 2.0, 12, BCA)) is True  # one inside the other
    zero = Interval(0.0, 0.0, 12, DEGENERATE)
    assert overlap_text(zero, c) == "no (an interval degenerate)"
    assert overlap(a, Interval(None, None, 1, ONE_SEED)) is None
    assert overlap_text(a, Interval(None, None, 1, ONE_SEED)) == "n/a (1 seed)"
    assert overlap_text(Interval(None, None, 0, NO_SEED), a) == "n/a (no seed)"
