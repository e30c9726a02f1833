"""The compiled per-planner-tick monitor update equals the numpy formulation it replaced,
counter for counter and episode for episode, on random seeded tick sequences."""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.run.simulation import (
    CHATTER_GAP_TICKS,
    CHATTER_MIN_CROSSINGS,
    _MonitorAccumulator,
)
from atm_dnf.state import FleetState


class NumpyMonitor:
    """The numpy formulation of _MonitorAccumulator.planner_tick (before the kernel)."""

    def __init__(
        self,
        n: int,
        goal_m: np.ndarray,
        goal_dir: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        self.goal_m, self.goal_dir, self.bounds = goal_m, goal_dir, bounds
        z = lambda: np.zeros(n, dtype=np.int64)  # noqa: E731
        self.active_ticks, self.guard_ticks = z(), z()
        self.crossings, self.chatter_episodes, self.run_len = z(), z(), z()
        self.last_cross = np.full(n, -(10**9))
        self.sign: np.ndarray | None = None
        self.clamped = np.zeros(n, dtype=bool)
        self.guard_start = np.full(n, np.nan)
        self.guard_last_t = np.full(n, np.nan)
        self.guard_last_k, self.guard_ep_ticks = z(), z()
        self.k = 0
        self.crossing_any: list[bool] = []
        self.guard_any: list[bool] = []

    def tick(
        self, t: float, position: np.ndarray, active: np.ndarray, guard: np.ndarray, u: np.ndarray
    ) -> list[tuple[float, int, float, int]]:
        k = self.k
        self.guard_any.append(bool(guard.any()))
        self.active_ticks += active
        self.guard_ticks += guard
        p = np.einsum("nc,nc->n", position - self.goal_m, self.goal_dir)
        sign = p >= 0.0
        crossed = False
        if self.sign is not None:
            flipped = (sign != self.sign) & active
            if flipped.any():
                crossed = True
                self.crossings += flipped
                close = flipped & (k - self.last_cross <= CHATTER_GAP_TICKS)
                self.run_len = np.where(flipped, np.where(close, self.run_len + 1, 1), self.run_len)
                self.chatter_episodes += flipped & (self.run_len == CHATTER_MIN_CROSSINGS)
                self.last_cross = np.where(flipped, k, self.last_cross)
        self.crossing_any.append(crossed)
        self.sign = sign
        if self.bounds is not None:
            lo, hi = self.bounds
            self.clamped = active & ((u <= lo) | (u >= hi))
        starting = guard & np.isnan(self.guard_start)
        self.guard_start[starting] = t
        self.guard_ep_ticks[starting] = 0
        self.guard_ep_ticks += guard
        self.guard_last_k[guard] = k
        self.guard_last_t[guard] = t
        ending = ~guard & ~np.isnan(self.guard_start) & (k - self.guard_last_k > CHATTER_GAP_TICKS)
        out = []
        for i in np.flatnonzero(ending):
            start = float(self.guard_start[i])
            out.append(
                (
                    start,
                    int(i),
                    float(self.guard_last_t[i]) + 0.1 - start,
                    int(self.guard_ep_ticks[i]),
                )
            )
        self.guard_start[ending] = np.nan
        self.k = k + 1
        return out


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("with_bounds", [True, False])
def test_kernel_equals_numpy_formulation(seed: int, with_bounds: bool) -> None:
    rng = np.random.default_rng(seed)
    n, ticks = 7, 400
    goal = rng.normal(0.0, 100.0, (n, 3))
    goal_dir = rng.normal(size=(n, 3))
    goal_dir /= np.linalg.norm(goal_dir, axis=1, keepdims=True)
    bounds = (np.full(n, 40.0), np.full(n, 60.0)) if with_bounds else None
    kernel = _MonitorAccumulator(ticks, goal, goal_dir, 0.1, bounds)
    reference = NumpyMonitor(n, goal, goal_dir, bounds)
    position = goal + rng.normal(0.0, 5.0, (n, 3))
    active = np.ones(n, dtype=bool)
    episodes_kernel, episodes_numpy = [], []
    for k in range(ticks):
        t = 0.1 * k
        position = position + rng.normal(0.0, 3.0, (n, 3))  # wanders across the goal planes
        if rng.random() < 0.01:
            active = active & (rng.random(n) > 0.2)  # aircraft leave now and then
        guard = (rng.random(n) < 0.15) & active
        u = rng.uniform(35.0, 65.0, n)
        v_terms = rng.random(n)
        state = FleetState(position, np.zeros((n, 3)), u, active.copy())
        episodes_kernel += kernel.planner_tick(t, state, u, guard, v_terms)
        episodes_numpy += reference.tick(t, position, active, guard, u)
        assert np.array_equal(kernel.clamped, reference.clamped)
    assert episodes_kernel == episodes_numpy
    assert len(episodes_numpy) > 10  # episodes did end
    for name in (
        "active_ticks",
        "guard_ticks",
        "crossings",
        "chatter_episodes",
        "run_len",
        "last_cross",
        "guard_ep_ticks",
        "guard_last_k",
    ):
        assert np.array_equal(getattr(kernel, name), getattr(reference, name)), name
    assert np.array_equal(kernel.guard_start, reference.guard_start, equal_nan=True)
    assert np.array_equal(kernel.crossing_any[:ticks], reference.crossing_any)
    assert np.array_equal(kernel.guard_any[:ticks], reference.guard_any)
    assert reference.chatter_episodes.sum() > 0  # chattering was seen
