"""The autopilot as a JSBSim system computes what the Python autopilot computes.

On a real JSBSim flight flown by the system (``autopilot/jsbsim_autopilot.xml``),
the Python :class:`autopilot.Autopilot` is fed, at every system update, the
airframe state the system saw, and both are compared: surface and throttle
commands, references, bank command and both saturation flags. JSBSim runs
Propagate before the systems and Auxiliary after them, so the system sees the
attitude and body rates of its own frame (read here after ``run()``) and the
airspeed, flight path, course and sideslip of the frame before (read before
``run()``).

The manoeuvre drives every limit: a turn-rate command beyond the envelope, a
speed target above the maximum, flight-path rates into the climb and descent
limits, and a course reversal that pulls the course leash.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from atm_dnf.dynamics.jsbsim_autopilot import AutopilotSystem, render_system
from atm_dnf.dynamics.jsbsim_fdm import JSBSIM_HZ, JSBSimAircraft, TrimRequest, quiet_jsbsim
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import AircraftProfile, load_profile
from atm_dnf.state import Commands, FleetState
from atm_dnf.units import ft_to_m
from autopilot import AirframeState, Autopilot, Targets, TrimPoint
from autopilot.pid import wrap_pi

#: Largest difference allowed between the two implementations (normalised commands,
#: m/s and rad alike). Both compute in double precision; seen: about 1e-14.
EQUAL_TOL = 1e-9
AUTOPILOT_HZ = 30
EXECRATE = JSBSIM_HZ // AUTOPILOT_HZ

_AUX_BEFORE_RUN = ("velocities/vt-fps", "flight-path/gamma-rad", "flight-path/psi-gt-rad")
_PROPAGATE_AFTER_RUN = (
    "attitude/phi-rad",
    "attitude/theta-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
)


def stress_manoeuvre(t: float, cruise: float, env: AircraftProfile) -> tuple[float, float, float]:
    """(speed [m/s], flight-path rate, course rate [rad/s]) that hits every limit."""
    e = env.envelope
    speed = cruise if t < 20.0 else e.max_speed_mps + 5.0  # above the envelope
    gamma_rate = 0.0
    if 4.0 <= t < 12.0:
        gamma_rate = 2.0 * e.max_elevation_rate_radps  # into the climb limit
    elif 12.0 <= t < 24.0:
        gamma_rate = -2.0 * e.max_elevation_rate_radps  # into the descent limit
    elif 24.0 <= t < 30.0:
        gamma_rate = e.max_elevation_rate_radps
    course_rate = 0.0
    if 2.0 <= t < 16.0:
        course_rate = 1.5 * e.max_turn_rate_radps  # beyond the turn-rate limit
    elif 16.0 <= t < 30.0:
        course_rate = -0.5 * e.max_turn_rate_radps
    return speed, gamma_rate, course_rate


def fly_side_by_side(
    name: str, duration_s: float, manoeuvre: Callable[[float, float, AircraftProfile], tuple]
) -> tuple[np.ndarray, int, int]:
    """Fly with the system; returns (max abs differences per quantity, updates, flag mismatches)."""
    profile = load_profile(name)
    cruise = profile.envelope.cruise_speed_mps
    quiet_jsbsim()
    with PrivateModels(with_autopilot=True) as models:
        ac = JSBSimAircraft(
            models, profile.jsbsim_model, piston=profile.piston, retract_gear=profile.retract_gear
        )
    trim = ac.trim(
        TrimRequest(
            37.62, -122.38, profile.envelope.reference_alt_m, cruise, math.radians(350.0), 0.0
        )
    )
    trim_point = TrimPoint(
        trim.airspeed_mps,
        trim.gamma_rad,
        trim.alpha_rad,
        trim.throttle,
        0.0,
        trim.aileron,
        trim.rudder,
    )
    fdm = ac.fdm

    def airframe(before: dict[str, float]) -> AirframeState:
        return AirframeState(
            north_m=0.0,
            east_m=0.0,
            down_m=0.0,
            airspeed_mps=ft_to_m(before["velocities/vt-fps"]),
            gamma_rad=before["flight-path/gamma-rad"],
            course_rad=wrap_pi(before["flight-path/psi-gt-rad"]),
            bank_rad=fdm["attitude/phi-rad"],
            pitch_rad=fdm["attitude/theta-rad"],
            p_radps=fdm["velocities/p-rad_sec"],
            q_radps=fdm["velocities/q-rad_sec"],
            r_radps=fdm["velocities/r-rad_sec"],
            alpha_rad=0.0,  # not used by the laws
            beta_rad=before["aero/beta-rad"],
        )

    start = {p: fdm[p] for p in (*_AUX_BEFORE_RUN, "aero/beta-rad")}
    start_airframe = airframe(start)
    limits, gains = profile.autopilot_limits(), profile.gains
    system = AutopilotSystem(fdm)
    system.engage(gains, limits, trim_point, EXECRATE, 1.0 / JSBSIM_HZ, start_airframe)
    python = Autopilot(gains, limits, trim_point)
    python.reset(start_airframe)
    worst = np.zeros(8)
    updates = mismatches = 0
    for k in range(round(duration_s * JSBSIM_HZ)):
        targets = manoeuvre(k / JSBSIM_HZ, cruise, profile)
        system.set_targets(*targets)
        before = {p: fdm[p] for p in (*_AUX_BEFORE_RUN, "aero/beta-rad")}
        ac.run()
        if k % EXECRATE != 0:
            continue
        out = python.update(Targets(*targets), airframe(before), 1.0 / AUTOPILOT_HZ)
        diag = python.diagnostics
        got = system.snapshot()
        diffs = [
            got.elevator - out.elevator,
            got.aileron - out.aileron,
            got.rudder - out.rudder,
            got.throttle - out.throttle,
            got.speed_ref_mps - diag.speed_ref_mps,
            got.gamma_ref_rad - diag.gamma_ref_rad,
            wrap_pi(got.course_ref_rad - diag.course_ref_rad),
            got.bank_cmd_rad - diag.bank_cmd_rad,
        ]
        worst = np.maximum(worst, np.abs(diffs))
        updates += 1
        mismatches += (got.envelope_saturated != diag.envelope_saturated) + (
            got.control_saturated != diag.control_saturated
        )
        assert not system.non_finite()
    return worst, updates, mismatches


@pytest.mark.parametrize("name", ["c172p", "737", "A320"])
def test_system_equals_the_python_autopilot(name: str) -> None:
    worst, updates, mismatches = fly_side_by_side(name, 36.0, stress_manoeuvre)
    assert updates == 36 * AUTOPILOT_HZ
    assert float(worst.max()) <= EQUAL_TOL, worst
    assert mismatches == 0


def test_stress_manoeuvre_reaches_the_limits() -> None:
    """The comparison above is only worth something if the limits were active."""
    profile = load_profile("c172p")
    model = JSBSimModel(
        [profile], LocalFrame(37.62, -122.38, profile.envelope.reference_alt_m), None, AUTOPILOT_HZ
    )
    cruise = profile.envelope.cruise_speed_mps
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([cruise])))
    envelope, control = [], []
    for k in range(36 * AUTOPILOT_HZ):
        u, el, az = stress_manoeuvre(k / AUTOPILOT_HZ, cruise, profile)
        model.step(Commands(np.array([u]), np.array([[0.0, el, az]])), 1.0 / AUTOPILOT_HZ)
        tracking = model.last_tracking
        assert tracking is not None
        envelope.append(bool(tracking.envelope_saturated[0]))
        control.append(bool(tracking.control_saturated[0]))
    assert 0.2 < np.mean(envelope) < 1.0
    assert np.any(control)


def test_trim_is_the_same_with_the_system_installed() -> None:
    """Disengaged, the system does not run, so the trim does not see it."""
    results = []
    for with_autopilot in (False, True):
        quiet_jsbsim()
        with PrivateModels(with_autopilot=with_autopilot) as models:
            ac = JSBSimAircraft(models, "c172p", piston=True, retract_gear=False)
        results.append(ac.trim(TrimRequest(37.62, -122.38, 1500.0, 50.0, 0.3, 0.0)))
    assert results[0] == results[1]


def test_every_engine_gets_the_throttle() -> None:
    text = render_system(2)
    assert text.count("<output>fcs/throttle-cmd-norm[") == 2
    profile = load_profile("737")
    model = JSBSimModel([profile], LocalFrame(37.62, -122.38, profile.envelope.reference_alt_m))
    cruise = profile.envelope.cruise_speed_mps
    model.reset(FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([cruise])))
    model.step(Commands(np.array([cruise + 20.0]), np.zeros((1, 3))), 2.0)
    fdm = model.aircraft[0].fdm
    assert fdm["fcs/throttle-cmd-norm[0]"] == fdm["fcs/throttle-cmd-norm[1]"]
    assert fdm["fcs/throttle-cmd-norm[0]"] == fdm["atm-ap/out/throttle-cmd-norm"]


def test_backend_choice() -> None:
    profile = load_profile("c172p")
    frame = LocalFrame(37.62, -122.38, 1500.0)
    assert JSBSimModel([profile], frame).autopilot_backend == "jsbsim"
    assert JSBSimModel([profile], frame, position_feedback=True).autopilot_backend == "python"
    with pytest.raises(ValueError, match="position feedback"):
        JSBSimModel([profile], frame, position_feedback=True, autopilot_backend="jsbsim")
    with pytest.raises(ValueError, match="autopilot_backend"):
        JSBSimModel([profile], frame, autopilot_backend="fortran")
