"""Statistics over a study's seeds: a bootstrap confidence interval, the interquartile mean, and whether two
intervals overlap (pure functions on the per-seed figures; scipy.stats does the resampling).

With a dozen seeds and successes that range from 0 to 93, a mean and a standard deviation hide how sure the
mean is: ``mean_interval`` gives the bootstrap 95% interval of the mean over the seeds (BCa, 9,999
resamples from a generator of a fixed seed, so that the same results give the same report), ``iqm`` the
mean of the middle half of the seeds (``scipy.stats.trim_mean(values, 0.25)``: a quarter of the seeds cut
from each end, rounded down, so below 4 seeds it is the mean), and ``ratio_interval`` the interval of the
success-violation ratio (the seeds resampled as pairs). The small cases are said as they are: no seed, no
interval; one seed, no interval; every resample giving one value (every seed the same), a degenerate
interval ``[x, x]`` that says nothing about the spread more seeds would show.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

CONFIDENCE = 0.95
"""The intervals' confidence level."""
RESAMPLES = 9999
"""Bootstrap resamples per interval (scipy's default)."""
SEED = 0
"""The bootstrap generator's seed: the report of the same results is the same, byte for byte."""

NO_SEED, ONE_SEED, DEGENERATE, BCA, PERCENTILE = "no seed", "1 seed", "degenerate", "BCa", "percentile"
"""How an interval was made (``Interval.method``): none without seeds or with one; ``[x, x]`` where every
resample gives x; BCa, or the percentile interval of the same resamples where BCa's acceleration cannot be
computed (its jackknife values all equal while the resamples differ)."""


@dataclass(frozen=True)
class Interval:
    """A confidence interval over seeds, or the reason there is none."""

    low: float | None
    """The lower end (None without an interval)."""
    high: float | None
    """The upper end (None without an interval)."""
    seeds: int
    """The seeds it is made of."""
    method: str
    """``NO_SEED``, ``ONE_SEED`` (no interval), ``DEGENERATE``, ``BCA`` or ``PERCENTILE``."""

    @property
    def exists(self) -> bool:
        return self.low is not None

    def text(self, digits: int = 2) -> str:
        """``[low, high]`` for the report's tables; ``degenerate`` after a degenerate one; why there is none."""
        if self.method == NO_SEED:
            return "-"
        if not self.exists:
            return "none (1 seed)"
        span = f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"
        return f"{span} degenerate" if self.method == DEGENERATE else span

    def as_dict(self) -> dict[str, Any]:
        return {"low": self.low, "high": self.high, "seeds": self.seeds, "method": self.method}


def iqm(values: Sequence[float]) -> float | None:
    """The interquartile mean: ``scipy.stats.trim_mean(values, 0.25)`` (None without values)."""
    from scipy.stats import trim_mean

    values = np.asarray(values, dtype=float)
    return float(trim_mean(values, 0.25)) if values.size else None


def success_violation_ratio(successes: np.ndarray, violations: np.ndarray, axis: int = -1) -> np.ndarray:
    """The ratio of the mean successes to the mean violations, violations floored at 1 (``run_records.ratio``),
    along ``axis`` (the seeds)."""
    return np.mean(successes, axis=axis) / np.maximum(np.mean(violations, axis=axis), 1.0)


def bootstrap_interval(
    samples: Sequence[Sequence[float]],
    statistic: Callable[..., np.ndarray],
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Interval:
    """The bootstrap interval of ``statistic`` (vectorized, reducing ``axis``) over the seeds of ``samples``,
    one array per argument, element k of each from seed k (resampled as pairs)."""
    from scipy.stats import bootstrap

    data = tuple(np.asarray(s, dtype=float) for s in samples)
    n = len(data[0])
    if any(len(d) != n for d in data):
        raise ValueError(f"samples of {[len(d) for d in data]} seeds: one value per seed in each")
    if n < 2:
        return Interval(None, None, n, NO_SEED if n == 0 else ONE_SEED)
    if all(np.ptp(d) == 0 for d in data):  # every resample is the data itself
        value = float(statistic(*data))
        return Interval(value, value, n, DEGENERATE)
    kwargs = dict(paired=len(data) > 1, vectorized=True, confidence_level=confidence)
    with warnings.catch_warnings():  # BCa's 0/0 where it cannot be computed: handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        result = bootstrap(data, statistic, n_resamples=resamples, rng=np.random.default_rng(seed), **kwargs)
    dist = result.bootstrap_distribution
    if np.ptp(dist) == 0:
        return Interval(float(dist[0]), float(dist[0]), n, DEGENERATE)
    low, high = result.confidence_interval
    method = BCA
    if not (np.isfinite(low) and np.isfinite(high)):
        result = bootstrap(data, statistic, n_resamples=0, bootstrap_result=result, method="percentile", **kwargs)
        (low, high), method = result.confidence_interval, PERCENTILE
    return Interval(float(low), float(high), n, method)


def mean_interval(values: Sequence[float], **kwargs) -> Interval:
    """The bootstrap interval of the mean over the seeds' ``values`` (keywords: ``bootstrap_interval``'s)."""
    return bootstrap_interval((values,), np.mean, **kwargs)


def ratio_interval(successes: Sequence[float], violations: Sequence[float], **kwargs) -> Interval:
    """The bootstrap interval of the success-violation ratio, the seeds' (successes, violations) resampled
    as pairs."""
    return bootstrap_interval((successes, violations), success_violation_ratio, **kwargs)


def overlap(a: Interval, b: Interval) -> bool | None:
    """Whether two intervals share a point (closed ends); None where either has none."""
    if not (a.exists and b.exists):
        return None
    return a.low <= b.high and b.low <= a.high


def overlap_text(a: Interval, b: Interval) -> str:
    """``yes`` / ``no`` for the report, ``n/a`` and why where an interval is missing, and a degenerate
    interval named (its overlap says only as much as its seeds)."""
    got = overlap(a, b)
    if got is None:
        return "n/a (no seed)" if min(a.seeds, b.seeds) == 0 else "n/a (1 seed)"
    degenerate = a.method == DEGENERATE or b.method == DEGENERATE
    return ("yes" if got else "no") + (" (an interval degenerate)" if degenerate else "")


@dataclass(frozen=True)
class SeedFigure:
    """One figure over the seeds: its mean, standard deviation, interquartile mean and interval."""

    mean: float | None
    std: float | None
    """numpy's (ddof 0), as the report's ``mean ± std``."""
    iqm: float | None
    interval: Interval

    def as_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "std": self.std, "iqm": self.iqm, "ci95": self.interval.as_dict()}


def describe(values: Sequence[float], **kwargs) -> SeedFigure:
    """Mean, std, IQM and bootstrap interval of the mean of the seeds' ``values``."""
    values = np.asarray(values, dtype=float)
    if not values.size:
        return SeedFigure(None, None, None, mean_interval(values, **kwargs))
    return SeedFigure(float(values.mean()), float(values.std()), iqm(values), mean_interval(values, **kwargs))


def describe_ratio(successes: Sequence[float], violations: Sequence[float], **kwargs) -> SeedFigure:
    """The success-violation ratio of the means, its interval (paired resamples) and, as its IQM, the ratio
    of the IQMs (violations floored at 1); no std (the ratio is one number of all the seeds)."""
    s, v = np.asarray(successes, dtype=float), np.asarray(violations, dtype=float)
    interval = ratio_interval(s, v, **kwargs)
    if not s.size:
        return SeedFigure(None, None, None, interval)
    return SeedFigure(float(success_violation_ratio(s, v)), None, iqm(s) / max(iqm(v), 1.0), interval)
