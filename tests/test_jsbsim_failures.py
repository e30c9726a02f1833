"""Every failure kind of the JSBSim model, forced: trim_failure, stall, loss_of_control,
ground_contact, non_finite. Each raises FlightModelFailure naming the kind and the aircraft."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import AircraftProfile, load_profile
from atm_dnf.state import Commands, FleetState

DT = 1.0 / 30.0


def c172p(**changes: dict[str, float]) -> AircraftProfile:
    """The c172p profile with replaced envelope / gains fields (bypassing validation)."""
    p = load_profile("c172p")
    if "envelope" in changes:
        p = dataclasses.replace(p, envelope=dataclasses.replace(p.envelope, **changes["envelope"]))
    if "gains" in changes:
        p = dataclasses.replace(p, gains=dataclasses.replace(p.gains, **changes["gains"]))
    return p


def fly(
    profile: AircraftProfile,
    command: tuple[float, float, float],
    duration_s: float,
    *,
    origin_alt_m: float = 1500.0,
    speed_mps: float = 50.0,
    second: AircraftProfile | None = None,
) -> FlightModelFailure:
    """Fly until a failure; returns it (fails the test if none happens)."""
    profiles = [profile] if second is None else [second, profile]
    n = len(profiles)
    model = JSBSimModel(profiles, LocalFrame(37.62, -122.38, origin_alt_m), None, 30)
    pos = np.zeros((n, 3))
    pos[:, 1] = 3000.0 * np.arange(n)
    u, el, az = command
    with pytest.raises(FlightModelFailure) as info:
        model.reset(FleetState(pos, np.zeros((n, 3)), np.full(n, speed_mps)))
        for _ in range(round(duration_s / DT)):
            model.step(Commands(np.full(n, u), np.tile([0.0, el, az], (n, 1))), DT)
    return info.value


@pytest.mark.parametrize("speed_mps", [10.0, 120.0])
def test_impossible_trim_speed_is_trim_failure(speed_mps: float) -> None:
    failure = fly(load_profile("c172p"), (50.0, 0.0, 0.0), 1.0, speed_mps=speed_mps)
    assert failure.kind == "trim_failure"
    assert failure.agent == 0
    assert "trimmable" in failure.detail  # JSBSim's own reason, captured by the logger


def test_full_nose_down_at_low_altitude_is_ground_contact() -> None:
    failure = fly(load_profile("c172p"), (50.0, -1.0, 0.0), 60.0, origin_alt_m=80.0)
    assert failure.kind == "ground_contact"
    assert "height above ground" in failure.detail


def test_speed_below_the_level_minimum_is_stall() -> None:
    # An envelope that allows 12 m/s (the c172p cannot fly level below 26 m/s).
    profile = c172p(envelope={"min_speed_mps": 12.0, "max_accel_mps2": 2.0})
    failure = fly(profile, (12.0, 0.0, 0.0), 60.0)
    assert failure.kind == "stall"
    assert "angle of attack" in failure.detail


def test_airspeed_far_below_the_minimum_is_stall() -> None:
    # Trimmed at 30 m/s, below 0.9 x a 40 m/s minimum: fails at once.
    failure = fly(c172p(envelope={"min_speed_mps": 40.0}), (40.0, 0.0, 0.0), 1.0, speed_mps=30.0)
    assert failure.kind == "stall"
    assert "airspeed" in failure.detail


def test_reversed_aileron_gain_is_loss_of_control() -> None:
    """A mis-rigged roll loop (aileron gain of the wrong sign) rolls the aircraft over."""
    profile = c172p(gains={"bank_kp": -3.5, "bank_kd": -0.7})
    failure = fly(profile, (50.0, 0.0, 0.05), 20.0, second=load_profile("c172p"))
    assert failure.kind == "loss_of_control"
    assert failure.agent == 1  # the index of the aircraft that failed, not the first
    assert "bank" in failure.detail


def test_nan_in_the_control_chain_is_non_finite() -> None:
    failure = fly(c172p(gains={"pitch_kp": math.nan}), (50.0, 0.0, 0.0), 5.0)
    assert failure.kind == "non_finite"


def test_nan_command_is_non_finite() -> None:
    model = JSBSimModel([load_profile("c172p")], LocalFrame(37.62, -122.38, 1500.0))
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([50.0])))
    with pytest.raises(FlightModelFailure) as info:
        model.step(Commands(np.array([math.nan]), np.zeros((1, 3))), DT)
    assert info.value.kind == "non_finite"


def test_step_must_be_whole_jsbsim_periods() -> None:
    model = JSBSimModel([load_profile("c172p")], LocalFrame(37.62, -122.38, 1500.0))
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([50.0])))
    with pytest.raises(ValueError, match="JSBSim periods"):
        model.step(Commands(np.array([50.0]), np.zeros((1, 3))), 0.001)
