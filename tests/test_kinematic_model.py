"""The kinematic model (1) against closed-form solutions."""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.dynamics.base import FlightModelFailure, _clip
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.state import Commands, FleetState

CIRCLE_TOL_M = 1e-9  # [m] position error after one full turn at dt = 10 ms


def _run(model: KinematicModel, commands: Commands, dt: float, steps: int) -> FleetState:
    state = model.state
    for _ in range(steps):
        state = model.step(commands, dt)
    return state


def test_level_turn_closes_its_circle() -> None:
    model = KinematicModel(1)
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1)))
    speed, rate = 2.0, 0.5  # [m/s], [rad/s]: radius 4 m
    steps = 1257
    dt = 2 * np.pi / rate / steps
    end = _run(model, Commands(np.array([speed]), np.array([[0.0, 0.0, rate]])), dt, steps)
    assert np.linalg.norm(end.position_m[0]) < CIRCLE_TOL_M
    assert end.orientation_rad[0, 2] == pytest.approx(0.0, abs=1e-9)


def test_climbing_straight_line_matches_closed_form() -> None:
    model = KinematicModel(2)
    ori = np.array([[0.0, 0.2, 0.3], [0.0, -0.1, -2.0]])
    model.reset(FleetState(np.zeros((2, 3)), ori, np.zeros(2)))
    end = _run(model, Commands(np.array([3.0, 1.0]), np.zeros((2, 3))), 0.05, 40)
    el, az = ori[:, 1], ori[:, 2]
    expected = (
        np.array([3.0, 1.0])[:, None]
        * 2.0
        * np.column_stack([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), -np.sin(el)])
    )
    np.testing.assert_allclose(end.position_m, expected, atol=1e-12)
    assert end.position_m[0, 2] < 0.0  # positive elevation climbs: z (down) decreases


def test_simpson_integration_is_fourth_order() -> None:
    """Halving dt divides the error of a climbing turn by about 2^4."""

    def error(steps: int) -> float:
        model = KinematicModel(1)
        model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1)))
        w = np.array([[0.0, 0.3, 0.7]])
        end = _run(model, Commands(np.array([1.0]), w), 2.0 / steps, steps)
        fine = KinematicModel(1)
        fine.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1)))
        ref = _run(fine, Commands(np.array([1.0]), w), 2.0 / 4096, 4096)
        return float(np.linalg.norm(end.position_m - ref.position_m))

    ratio = error(16) / error(32)
    assert 12.0 < ratio < 20.0


def test_inactive_agents_do_not_move() -> None:
    model = KinematicModel(2)
    model.reset(
        FleetState(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.array([True, False]))
    )
    end = _run(model, Commands(np.ones(2), np.ones((2, 3))), 0.1, 10)
    assert np.all(end.position_m[1] == 0.0) and np.all(end.orientation_rad[1] == 0.0)
    assert end.position_m[0, 0] > 0.0


def test_non_finite_commands_are_refused() -> None:
    model = KinematicModel(2)
    model.reset(FleetState(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)))
    with pytest.raises(FlightModelFailure) as err:
        model.step(Commands(np.array([1.0, np.nan]), np.zeros((2, 3))), 0.01)
    assert err.value.kind == "non_finite" and err.value.agent == 1


def test_wrong_shapes_are_refused() -> None:
    model = KinematicModel(2)
    model.reset(FleetState(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)))
    with pytest.raises(ValueError, match="u_mps"):
        model.step(Commands(np.ones(3), np.zeros((3, 3))), 0.01)


def test_envelope_clip_gives_np_clips_values_bit_for_bit() -> None:
    """base._clip replaces np.clip in clip_to_envelope: same values, NaN and signed zeros."""
    rng = np.random.default_rng(7)
    x = rng.normal(size=2000)
    low = rng.normal(size=2000) - 0.5
    high = low + rng.uniform(-0.2, 2.0, size=2000)  # some empty ranges (low > high)
    x[:20], low[20:40], high[40:60] = np.nan, np.nan, np.nan
    x[60:70], low[60:65], low[65:70], high[60:70] = -0.0, 0.0, -0.0, 1.0
    expected = np.clip(x, low, high)
    got = _clip(x, low, high)
    np.testing.assert_array_equal(got, expected)
    assert np.array_equal(np.signbit(got), np.signbit(expected))
