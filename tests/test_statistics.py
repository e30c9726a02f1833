"""Intervals and paired tests of analysis.statistics against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.statistics import (
    BOOTSTRAP,
    MCNEMAR,
    WILCOXON,
    WILSON,
    T,
    bootstrap_interval,
    estimate,
    mcnemar_exact,
    paired_compare,
    wilson_interval,
)

Z_975 = 1.959963984540054  # standard normal 0.975 quantile (tables: 1.960)
HAND = 1e-12  # a closed form evaluated two ways


def _wilson_by_hand(k: int, n: int) -> tuple[float, float]:
    """(p + z^2 / 2n -/+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)."""
    p, z2 = k / n, Z_975**2
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z_975 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return centre - half, centre + half


def test_wilson_matches_the_hand_computed_one_in_three() -> None:
    """The issue's rate 0.333 (1 of 3): t gave -1.10 to 1.77, Wilson 0.0615 to 0.7923."""
    lo, hi = wilson_interval(1, 3)
    hand_lo, hand_hi = _wilson_by_hand(1, 3)
    assert lo == pytest.approx(hand_lo, abs=HAND) and hi == pytest.approx(hand_hi, abs=HAND)
    assert lo == pytest.approx(0.06149, abs=1e-5) and hi == pytest.approx(0.79234, abs=1e-5)


@pytest.mark.parametrize("k,n", [(0, 1), (1, 1), (0, 200), (200, 200), (3, 7), (115, 200)])
def test_wilson_stays_within_zero_and_one(k: int, n: int) -> None:
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    hand_lo, hand_hi = _wilson_by_hand(k, n)
    assert lo == pytest.approx(max(hand_lo, 0.0), abs=1e-9)
    assert hi == pytest.approx(min(hand_hi, 1.0), abs=1e-9)


def test_estimate_names_its_method() -> None:
    assert estimate(np.array([0.0, 1.0, 0.0]), "los_dnf_any").method == WILSON
    assert estimate(np.array([0.5, 1.0, 1.0]), "reached_goal_fraction").method == BOOTSTRAP
    assert estimate(np.array([0.5, 1.0, 2.0]), "min_separation_m").method == T
    frac = estimate(np.array([0.5, 1.0, 1.0, 0.5]), "reached_goal_fraction")
    assert 0.5 <= frac.low <= frac.mean <= frac.high <= 1.0  # inside the data's range


def test_mcnemar_on_a_hand_made_table() -> None:
    """b = 1, c = 9 discordant pairs: p = 2 P(X <= 1 | 10, 1/2) = 2 x 11 / 1024."""
    assert mcnemar_exact(1, 9) == pytest.approx(22.0 / 1024.0, abs=1e-15)
    assert mcnemar_exact(9, 1) == pytest.approx(22.0 / 1024.0, abs=1e-15)
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 5) == pytest.approx(1.0, abs=1e-15)


def test_paired_compare_of_losses_uses_mcnemar() -> None:
    # 2 x 2 table: both lose 3, only a 1, only b 9, neither 7 (20 encounters)
    a = np.array([1] * 3 + [1] * 1 + [0] * 9 + [0] * 7, dtype=float)
    b = np.array([1] * 3 + [0] * 1 + [1] * 9 + [0] * 7, dtype=float)
    c = paired_compare(a, b)
    assert c.test == MCNEMAR and c.n_pairs == 20
    assert (c.discordant_a, c.discordant_b) == (1, 9)
    assert c.p_value == pytest.approx(22.0 / 1024.0, abs=1e-15)
    assert c.mean_difference == pytest.approx(-8.0 / 20.0, abs=1e-15)
    assert -1.0 <= c.low <= c.mean_difference <= c.high <= 1.0


def test_paired_compare_of_a_continuous_measure_uses_wilcoxon() -> None:
    rng = np.random.default_rng(3)
    b = rng.normal(10.0, 1.0, size=30)
    a = b + 0.5 + rng.normal(0.0, 0.1, size=30)
    c = paired_compare(a, b)
    assert c.test == WILCOXON and c.interval_method == T
    assert c.p_value < 1e-6  # every difference positive: the exact p is 2 / 2^30
    assert c.low < c.mean_difference < c.high
    assert c.mean_difference == pytest.approx(float(np.mean(a - b)), abs=1e-12)


def test_bootstrap_is_seeded() -> None:
    x = np.random.default_rng(1).normal(size=40)
    assert bootstrap_interval(x) == bootstrap_interval(x)
