"""The compiled pieces of the planner tick equal the numpy they replaced, bit for bit.

``gather_truth_tracks`` (the truth tracks of ideal surveillance) against
``speed * forward_unit_vector(...)`` and fancy indexing; the capture screen
``any_possibly_within`` never says "nobody near" where numpy's exact distance test
finds someone, and ``CaptureRule.captured`` equals the all-numpy rule, on seeded random
fleets with aircraft exactly at, just inside and just outside their radius.
"""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.planners.truth_kernel import gather_truth_tracks
from atm_dnf.run.capture import CaptureRule, any_possibly_within
from atm_dnf.state import AZIMUTH, FleetState, forward_unit_vector, wrap_angle

N_CASES = 1000


def _random_fleet(rng: np.random.Generator, n: int) -> FleetState:
    position = rng.normal(0.0, 3000.0, (n, 3))
    orientation = rng.uniform(-7.0, 7.0, (n, 3))  # beyond +-pi too
    speed = rng.uniform(0.0, 250.0, n)
    speed[rng.random(n) < 0.1] = 0.0  # zero speeds
    return FleetState(position, orientation, speed)


def test_gather_truth_tracks_equals_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(12)
    for _ in range(N_CASES):
        n = int(rng.integers(1, 40))
        fleet = _random_fleet(rng, n)
        radius = rng.uniform(10.0, 5000.0, n)
        cols = rng.integers(0, n, int(rng.integers(0, 3 * n))).astype(np.int64)
        position, velocity, radius_e = gather_truth_tracks(
            cols, fleet.position_m, fleet.speed_mps, fleet.orientation_rad, radius
        )
        expected_velocity = fleet.speed_mps[:, None] * forward_unit_vector(
            fleet.orientation_rad[:, 1], fleet.orientation_rad[:, 2]
        )
        np.testing.assert_array_equal(position, fleet.position_m[cols])
        np.testing.assert_array_equal(velocity, expected_velocity[cols])  # every bit
        np.testing.assert_array_equal(radius_e, radius[cols])
        assert position.shape == velocity.shape == (cols.size, 3)


def _numpy_captured(rule: CaptureRule, state: FleetState, goal: np.ndarray, goal_att: np.ndarray):  # type: ignore[no-untyped-def]
    """The capture rule as it was, all numpy (the oracle)."""
    offset = state.position_m - goal
    distance = np.sqrt(np.add.reduce(offset * offset, axis=1))
    near = distance <= rule.radius_m
    heading = np.abs(wrap_angle(state.orientation_rad[:, AZIMUTH] - goal_att[:, 1]))
    return near & (heading <= rule.heading_tol_rad)


@pytest.mark.parametrize("placement", ["far", "at_the_radius", "mixed"])
def test_capture_screen_and_rule_equal_the_numpy_rule(placement: str) -> None:
    rng = np.random.default_rng({"far": 1, "at_the_radius": 2, "mixed": 3}[placement])
    hits = 0
    for _ in range(N_CASES):
        n = int(rng.integers(1, 12))
        fleet = _random_fleet(rng, n)
        radius = rng.uniform(100.0, 1000.0, n)
        direction = rng.normal(size=(n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        if placement == "far":
            gap = radius * rng.uniform(1.0 + 1e-9, 5.0, n)
        elif placement == "at_the_radius":  # within a few ulps of the radius, either side
            gap = radius * (1.0 + rng.integers(-4, 5, n) * np.finfo(float).eps)
        else:
            gap = radius * rng.uniform(0.0, 2.0, n)
        goal = fleet.position_m - direction * gap[:, None]
        if rng.random() < 0.1:  # a non-finite position somewhere
            fleet.position_m[int(rng.integers(n)), int(rng.integers(3))] = np.nan
        goal_att = rng.uniform(-np.pi, np.pi, (n, 2))
        goal_att[:, 1] = np.where(
            rng.random(n) < 0.5, fleet.orientation_rad[:, AZIMUTH], goal_att[:, 1]
        )
        rule = CaptureRule(radius, np.radians(45.0), "leave", (2.0, 2.0, 2.0))
        expected = _numpy_captured(rule, fleet, goal, goal_att)
        offset = fleet.position_m - goal
        exact_near = np.sqrt(np.add.reduce(offset * offset, axis=1)) <= radius
        if exact_near.any():
            assert any_possibly_within(fleet.position_m, goal, radius)  # never a false "no"
        got = rule.captured(fleet, goal, goal_att)
        np.testing.assert_array_equal(got, expected)
        assert got.dtype == np.bool_ and got.shape == (n,)
        hits += int(expected.any())
    if placement != "far":
        assert hits > N_CASES // 10  # the exact test was exercised, not only the screen
