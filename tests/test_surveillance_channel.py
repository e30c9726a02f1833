"""Channel model: loss rates, Gilbert-Elliott bursts, range, latency, noise, seeding."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from atm_dnf.scenario.model import BurstLoss, SurveillanceSettings
from atm_dnf.surveillance.channel import (
    BLOCKED,
    DELIVERED,
    LOST,
    NOT_LISTENING,
    OUT_OF_RANGE,
    ChannelModel,
)

N = 6
N_BROADCASTS = 4000
Z = 5.0  # binomial tolerance in standard deviations
BASE = SurveillanceSettings(kind="mavlink")


def _fates(settings, n_broadcasts=N_BROADCASTS, seed=3, positions=None, **kw):
    ch = ChannelModel(settings, N, seed, **kw)
    pos = np.zeros((N, 3)) if positions is None else positions
    on = np.ones(N, dtype=bool)
    return ch, [ch.fate(pos, on, on) for _ in range(n_broadcasts)]


def _within_binomial(k: int, n: int, p: float) -> bool:
    return abs(k - n * p) <= Z * np.sqrt(n * p * (1 - p))


def test_independent_loss_rate():
    _, fates = _fates(replace(BASE, drop_prob=0.2))
    off = ~np.eye(N, dtype=bool)
    lost = sum(int((f.code[off] == LOST).sum()) for f in fates)
    assert _within_binomial(lost, N_BROADCASTS * N * (N - 1), 0.2)
    assert all((f.code[np.eye(N, dtype=bool)] == NOT_LISTENING).all() for f in fates)


def test_gilbert_elliott_rate_and_burst_length():
    p_gb, p_bg = 0.05, 0.25
    _, fates = _fates(replace(BASE, burst=BurstLoss(p_gb, p_bg, 1.0)), n_broadcasts=20_000)
    lost = np.array([f.code[0, 1] == LOST for f in fates])
    stationary = p_gb / (p_gb + p_bg)
    assert lost.mean() == pytest.approx(stationary, abs=0.03)
    # lengths of runs of losses: geometric with mean 1 / p_bg
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]])))
    runs = edges[1::2] - edges[::2]
    assert runs.mean() == pytest.approx(1.0 / p_bg, rel=0.15)
    # bursty: a loss is followed by a loss far more often than the average rate
    assert (lost[1:] & lost[:-1]).sum() / lost[:-1].sum() > 2 * stationary


def test_range_limit_and_blocked_links():
    pos = np.zeros((N, 3))
    pos[:, 0] = np.arange(N) * 10.0  # 10 m apart on a line
    mask = np.ones((N, N), dtype=bool)
    mask[2, 0] = False
    _, fates = _fates(replace(BASE, range_m=25.0), n_broadcasts=10, positions=pos, link_mask=mask)
    d = np.abs(np.arange(N)[:, None] - np.arange(N)[None, :]) * 10.0
    for f in fates:
        assert np.all(f.code[(d > 25.0)] == OUT_OF_RANGE)
        assert f.code[2, 0] == BLOCKED
        near = (d <= 25.0) & (d > 0) & mask
        assert np.all(f.code[near] == DELIVERED)


def test_latency_and_jitter_bounds():
    _, fates = _fates(replace(BASE, latency_s=0.5, jitter_s=0.1), n_broadcasts=500)
    delays = np.concatenate([f.delay_s.ravel() for f in fates])
    assert delays.min() >= 0.5 and delays.max() < 0.6
    assert delays.mean() == pytest.approx(0.55, abs=0.005)


def test_sender_noise_std_and_common_random_numbers():
    s = replace(BASE, position_noise_m=2.0, velocity_noise_mps=0.5)
    ch = ChannelModel(s, N, seed=9)
    draws = [ch.sender_noise() for _ in range(3000)]
    p = np.stack([d[0] for d in draws])
    v = np.stack([d[1] for d in draws])
    assert p.std() == pytest.approx(2.0, rel=0.03) and v.std() == pytest.approx(0.5, rel=0.03)
    # changing the loss settings leaves the noise draws unchanged (independent streams)
    ch2 = ChannelModel(replace(s, drop_prob=0.5, jitter_s=0.2), N, seed=9)
    on = np.ones(N, dtype=bool)
    ch2.fate(np.zeros((N, 3)), on, on)
    assert np.array_equal(ch2.sender_noise()[0], draws[0][0])


def test_same_seed_same_fates_other_seed_differs():
    s = replace(BASE, drop_prob=0.3, jitter_s=0.1)
    _, a = _fates(s, n_broadcasts=50, seed=1)
    _, b = _fates(s, n_broadcasts=50, seed=1)
    _, c = _fates(s, n_broadcasts=50, seed=2)
    assert all(
        np.array_equal(x.code, y.code) and np.array_equal(x.delay_s, y.delay_s)
        for x, y in zip(a, b, strict=True)
    )
    assert not all(np.array_equal(x.code, y.code) for x, y in zip(a, c, strict=True))
