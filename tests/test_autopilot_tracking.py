"""The autopilot flies a stated climbing-then-descending turn on JSBSim within stated errors.

The manoeuvre (c172p at 1500 m, 50 m/s; commands at 30 Hz, autopilot at 30 Hz):

====== =====================================================================
t [s]  command
====== =====================================================================
0-5    straight and level
5-65   right turn at 4 deg/s (240 deg of course)
5-7    flight path up at 1.5 deg/s to +3 deg (climbing turn)
30-34  flight path down at 1.5 deg/s to -3 deg (descending turn)
55-57  flight path up at 1.5 deg/s back to level
70-90  speed ramp at 0.25 m/s^2 from 50 to 55 m/s
====== =====================================================================

The errors are those of the aircraft against the ideal kinematic reference (the
commanded rates and speed integrated exactly), over the whole 90 s: RMS at most
2 deg in course, 0.5 deg in flight-path angle and 1 m/s in airspeed. The same
manoeuvre scaled to airliner rates (0.8 deg/s, +-2 deg, 0.5 deg/s) is flown by
the 737 and the A320.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import envelope_of_profiles, load_profile
from atm_dnf.state import AZIMUTH, BANK, ELEVATION, Commands, FleetState, wrap_angle

COURSE_RMS_DEG = 2.0
GAMMA_RMS_DEG = 0.5
SPEED_RMS_MPS = 1.0
DT = 1.0 / 30.0


def light_manoeuvre(t: float, v0: float) -> tuple[float, float, float]:
    """(speed [m/s], flight-path rate, course rate [rad/s]) at time t."""
    el = az = 0.0
    if 5.0 <= t < 7.0 or 55.0 <= t < 57.0:
        el = math.radians(1.5)
    if 30.0 <= t < 34.0:
        el = -math.radians(1.5)
    if 5.0 <= t < 65.0:
        az = math.radians(4.0)
    u = v0 + (min(5.0, 0.25 * (t - 70.0)) if t >= 70.0 else 0.0)
    return u, el, az


def airliner_manoeuvre(t: float, v0: float) -> tuple[float, float, float]:
    el = az = 0.0
    if 10.0 <= t < 14.0 or 110.0 <= t < 114.0:
        el = math.radians(0.5)
    if 60.0 <= t < 68.0:
        el = -math.radians(0.5)
    if 10.0 <= t < 130.0:
        az = math.radians(0.8)
    u = v0 + (min(10.0, 0.3 * (t - 140.0)) if t >= 140.0 else 0.0)
    return u, el, az


def fly(name: str, manoeuvre, duration_s: float) -> dict[str, np.ndarray]:
    profile = load_profile(name)
    env = profile.envelope
    model = JSBSimModel(
        [profile], LocalFrame(37.62, -122.38, env.reference_alt_m), envelope_of_profiles([profile])
    )
    v0 = env.cruise_speed_mps
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([v0])))
    gamma_ref = course_ref = 0.0
    rows = []
    for k in range(round(duration_s / DT)):
        u, el, az = manoeuvre(k * DT, v0)
        state = model.step(Commands(np.array([u]), np.array([[0.0, el, az]])), DT)
        gamma_ref += el * DT
        course_ref += az * DT
        rows.append(
            (
                state.speed_mps[0] - u,
                state.orientation_rad[0, ELEVATION] - gamma_ref,
                float(wrap_angle(state.orientation_rad[0, AZIMUTH] - course_ref)),
                state.orientation_rad[0, BANK],
            )
        )
    r = np.array(rows)
    return {
        "speed": r[:, 0],
        "gamma": np.degrees(r[:, 1]),
        "course": np.degrees(r[:, 2]),
        "bank": np.degrees(r[:, 3]),
    }


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def test_c172p_climbing_then_descending_turn() -> None:
    err = fly("c172p", light_manoeuvre, 90.0)
    assert rms(err["course"]) <= COURSE_RMS_DEG
    assert rms(err["gamma"]) <= GAMMA_RMS_DEG
    assert rms(err["speed"]) <= SPEED_RMS_MPS
    # The turn was really flown (about 20 deg of bank) and the bank limit held.
    assert 15.0 < np.abs(err["bank"]).max() <= 30.0 + 1.0


@pytest.mark.parametrize("name", ["737", "A320"])
def test_airliner_climbing_then_descending_turn(name: str) -> None:
    err = fly(name, airliner_manoeuvre, 180.0)
    assert rms(err["course"]) <= COURSE_RMS_DEG
    assert rms(err["gamma"]) <= GAMMA_RMS_DEG
    assert rms(err["speed"]) <= SPEED_RMS_MPS
    assert np.abs(err["bank"]).max() <= 25.0 + 1.0
