"""The compiled end-of-step read-back equals the scalar Python path bit for bit and flags
exactly the aircraft that the exact failure checks reject."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atm_dnf.dynamics.jsbsim_failures import FailureThresholds
from atm_dnf.dynamics.jsbsim_fdm import FdmSample
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.jsbsim_readback import (
    clip_targets,
    fleet_readback,
    frame_parameters,
    readback_columns,
)
from atm_dnf.geodesy import FastLocalFrame, LocalFrame
from atm_dnf.profiles import load_profile
from atm_dnf.state import Commands, FleetState
from atm_dnf.units import ft_to_m
from autopilot.pid import wrap_pi

N_FIELDS = len(FdmSample._fields)
FRAME = FastLocalFrame(LocalFrame(37.62, -122.38, 1500.0))
LIMITS = FailureThresholds.from_si(
    min_agl_m=150.0,
    stall_alpha_rad=0.28,
    min_speed_fraction=0.9,
    min_speed_mps=30.0,
    max_bank_rad=math.radians(80.0),
    min_pitch_rad=math.radians(-45.0),
    max_pitch_rad=math.radians(45.0),
)


def limits_table(n: int) -> np.ndarray:
    """(N, 6) thresholds in the kernel's order."""
    row = [
        LIMITS.min_agl_ft,
        LIMITS.stall_alpha_rad,
        LIMITS.min_airspeed_fps,
        LIMITS.max_bank_rad,
        LIMITS.min_pitch_rad,
        LIMITS.max_pitch_rad,
    ]
    return np.tile(row, (n, 1))


def healthy_values(n: int, seed: int) -> np.ndarray:
    """(N, FdmSample fields) of flying aircraft within every limit, random (seeded)."""
    rng = np.random.default_rng(seed)
    f = {name: i for i, name in enumerate(FdmSample._fields)}
    v = np.zeros((n, N_FIELDS))
    v[:, f["lat_deg"]] = 37.62 + rng.uniform(-0.5, 0.5, n)
    v[:, f["lon_deg"]] = -122.38 + rng.uniform(-0.5, 0.5, n)
    v[:, f["alt_m"]] = rng.uniform(1000.0, 3000.0, n)
    v[:, f["agl_ft"]] = rng.uniform(3000.0, 9000.0, n)
    v[:, f["airspeed_fps"]] = rng.uniform(100.0, 250.0, n)
    v[:, f["gamma_rad"]] = rng.uniform(-0.2, 0.2, n)
    v[:, f["course_rad"]] = rng.uniform(0.0, 2.0 * math.pi, n)
    v[:, f["bank_rad"]] = rng.uniform(-1.0, 1.0, n)
    v[:, f["pitch_rad"]] = rng.uniform(-0.3, 0.3, n)
    for name in ("p_radps", "q_radps", "r_radps", "beta_rad"):
        v[:, f[name]] = rng.normal(0.0, 0.05, n)
    v[:, f["alpha_rad"]] = rng.uniform(0.0, 0.15, n)
    return v


def run_kernel(values: np.ndarray, flag_column: int = -1) -> tuple[int, np.ndarray]:
    table = np.empty((values.shape[0], 7))
    suspect = fleet_readback(
        values,
        N_FIELDS,
        readback_columns(flag_column),
        limits_table(values.shape[0]),
        frame_parameters(FRAME),
        table,
    )
    return suspect, table


def test_table_equals_the_scalar_path_bit_for_bit() -> None:
    values = healthy_values(200, seed=7)
    suspect, table = run_kernel(values)
    assert suspect == -1
    for row, got in zip(values.tolist(), table, strict=True):
        s = FdmSample(*row)
        want = (
            *FRAME.geodetic_to_ned(s.lat_deg, s.lon_deg, s.alt_m),
            s.bank_rad,
            s.gamma_rad,
            wrap_pi(s.course_rad),
            ft_to_m(s.airspeed_fps),
        )
        assert got.tolist() == list(want)  # exact: same operations in the same order


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("agl_ft", 100.0),  # below 150 m
        ("alpha_rad", 0.3),  # beyond the stall angle
        ("airspeed_fps", 80.0),  # below 0.9 x 30 m/s = 88.6 ft/s
        ("bank_rad", -1.5),  # beyond 80 deg
        ("pitch_rad", 0.9),  # beyond 45 deg
        ("pitch_rad", -0.9),
        ("q_radps", math.nan),
        ("beta_rad", math.inf),
    ],
)
def test_first_broken_aircraft_is_flagged(field: str, value: float) -> None:
    values = healthy_values(5, seed=3)
    values[3, FdmSample._fields.index(field)] = value
    values[4, FdmSample._fields.index(field)] = value
    suspect, _ = run_kernel(values)
    assert suspect == 3


def test_autopilot_flag_column_is_tested() -> None:
    values = np.column_stack([healthy_values(4, seed=5), np.zeros((4, 2))])
    assert run_kernel(values, flag_column=N_FIELDS)[0] == -1
    values[2, N_FIELDS] = 1.0
    assert run_kernel(values, flag_column=N_FIELDS)[0] == 2
    assert run_kernel(values, flag_column=-1)[0] == -1  # no flag column: not read


def test_target_clip_equals_numpy() -> None:
    rng = np.random.default_rng(11)
    n = 300
    u = rng.uniform(20.0, 90.0, n)
    omega = rng.normal(0.0, 0.3, (n, 3))
    omega[:5, 1:] = 0.0  # on no bound
    low = np.tile([35.0, -0.1, -0.2], (n, 1))
    high = np.tile([70.0, 0.1, 0.2], (n, 1))
    flown = np.empty((n, 3))
    saturated = np.empty(n, dtype=bool)
    clip_targets(u, omega, low, high, flown, saturated)
    target = np.column_stack([u, omega[:, 1:]])
    want = np.minimum(np.maximum(target, low), high)
    assert np.array_equal(flown, want)
    assert np.array_equal(saturated, (want != target).any(axis=1))
    assert 0 < saturated.sum() < n  # both cases seen


def test_model_samples_are_the_fdm_properties() -> None:
    """The flat read-back holds each aircraft's FdmSample, field by field, as read by name."""
    model = JSBSimModel([load_profile("c172p")] * 2, LocalFrame(37.62, -122.38, 1500.0), None)
    position = np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, 0.0]])
    model.reset(FleetState(position, np.zeros((2, 3)), np.full(2, 50.0)))
    model.step(Commands(np.full(2, 50.0), np.tile([0.0, 0.0, 0.05], (2, 1))), 0.5)
    got = model.last_samples()
    want = [ac.read() for ac in model.aircraft]
    assert got == want  # exact: the same getters, read after the same frame
    state = model.state
    assert state.speed_mps.tolist() == [ft_to_m(s.airspeed_fps) for s in want]
    assert state.orientation_rad[:, 2].tolist() == [wrap_pi(s.course_rad) for s in want]
