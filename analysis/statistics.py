"""Intervals and paired tests of the batch reports, each named for the method it uses.

* Proportions (a 0/1 measure per run): Wilson score interval,
  ``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``; always
  within [0, 1].
* Means of continuous measures: Student-t interval (``scipy.stats.t``);
  measures bounded to [0, 1] by construction (names ending in ``_fraction``):
  bootstrap percentile interval (``scipy.stats.bootstrap``, seeded), which
  stays inside the range of the data.
* Paired comparisons of two resolvers flown on the same encounters: for a 0/1
  measure the exact McNemar test (a two-sided binomial test of the discordant
  pairs, b of one kind and c of the other, against p = 1/2) and a bootstrap
  percentile interval of the mean paired difference; for a continuous measure
  the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``) and a t interval of
  the mean paired difference.

Every function returns NaN where the sample is too small to say anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
"""Confidence level of every interval."""

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0

WILSON = "wilson"
T = "t"
BOOTSTRAP = "bootstrap_percentile"
MCNEMAR = "mcnemar_exact"
WILCOXON = "wilcoxon_signed_rank"


def is_binary(values: np.ndarray) -> bool:
    """True if every value is 0 or 1 (and there is at least one)."""
    v = np.asarray(values, dtype=float)
    return bool(v.size) and bool(np.all((v == 0.0) | (v == 1.0)))


def wilson_interval(successes: int, trials: int, level: float = LEVEL) -> tuple[float, float]:
    """Wilson score interval of a proportion ``successes / trials`` (NaN for no trials)."""
    if trials <= 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=level, method="wilson"
    )
    return float(ci.low), float(ci.high)


def t_interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """Two-sided Student-t interval of the mean (NaN for fewer than 2 values).

    :func:`scipy.stats.t.interval` with ``n - 1`` degrees of freedom around the
    sample mean, scaled by the standard error ``s / sqrt(n)``; equal values give
    the value itself.
    """
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return math.nan, math.nan
    sem = float(stats.sem(v))
    mean = float(np.mean(v))
    if sem == 0.0:
        return mean, mean
    lo, hi = stats.t.interval(level, len(v) - 1, loc=mean, scale=sem)
    return float(lo), float(hi)


def bootstrap_interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (seeded; NaN for fewer than 2 values)."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return math.nan, math.nan
    if np.all(v == v[0]):
        return float(v[0]), float(v[0])
    res = stats.bootstrap(
        (v,),
        np.mean,
        confidence_level=level,
        n_resamples=BOOTSTRAP_RESAMPLES,
        method="percentile",
        random_state=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


@dataclass(frozen=True)
class Estimate:
    """A mean (or proportion) with its interval and the interval's method."""

    mean: float
    low: float
    high: float
    method: str


def estimate(values: np.ndarray, name: str = "") -> Estimate:
    """The mean of ``values`` with the interval its kind calls for (module docstring)."""
    v = np.asarray(values, dtype=float)
    mean = float(np.mean(v)) if len(v) else math.nan
    if is_binary(v):
        return Estimate(mean, *wilson_interval(int(v.sum()), len(v)), WILSON)
    if name.endswith("_fraction"):
        return Estimate(mean, *bootstrap_interval(v), BOOTSTRAP)
    return Estimate(mean, *t_interval(v), T)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value of ``b`` and ``c`` discordant pairs (1 when none)."""
    if b + c == 0:
        return 1.0
    return float(stats.binomtest(int(b), int(b + c), 0.5).pvalue)


@dataclass(frozen=True)
class PairedComparison:
    """Resolver a against resolver b on the same encounters (difference = a - b).

    Attributes
    ----------
    n_pairs : int
    mean_a, mean_b, mean_difference : float
    low, high : float
        Interval of the mean difference.
    interval_method, test : str
    p_value : float
    discordant_a, discordant_b : int
        0/1 measures: pairs with a = 1, b = 0 and with a = 0, b = 1 (else 0).
    """

    n_pairs: int
    mean_a: float
    mean_b: float
    mean_difference: float
    low: float
    high: float
    interval_method: str
    test: str
    p_value: float
    discordant_a: int = 0
    discordant_b: int = 0


def paired_compare(a: np.ndarray, b: np.ndarray) -> PairedComparison:
    """Compare paired samples ``a`` and ``b`` (same length, finite)."""
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    n = len(x)
    diff = x - y
    mean_a = float(np.mean(x)) if n else math.nan
    mean_b = float(np.mean(y)) if n else math.nan
    mean_d = float(np.mean(diff)) if n else math.nan
    if n and is_binary(np.concatenate([x, y])):
        da = int(np.sum((x == 1.0) & (y == 0.0)))
        db = int(np.sum((x == 0.0) & (y == 1.0)))
        lo, hi = bootstrap_interval(diff)
        return PairedComparison(
            n, mean_a, mean_b, mean_d, lo, hi, BOOTSTRAP, MCNEMAR, mcnemar_exact(da, db), da, db
        )
    lo, hi = t_interval(diff)
    if n < 1 or np.all(diff == 0.0):
        p = 1.0 if n else math.nan
    else:
        p = float(stats.wilcoxon(diff, zero_method="wilcox").pvalue)
    return PairedComparison(n, mean_a, mean_b, mean_d, lo, hi, T, WILCOXON, p)
