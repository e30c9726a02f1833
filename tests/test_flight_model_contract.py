"""One contract suite, run on every FlightModel: kinematic and JSBSim c172p (both autopilot
backends), flyable envelope.

What every model must do (tolerances are named below and hold for both):

- shapes: reset and step return (N, 3) positions and orientations and (N,) speeds,
  also for one aircraft;
- determinism: the same initial state and commands give bit-identical states;
- holding a course: straight and level for 60 s stays on course, height and speed;
- step responses: speed, azimuth and elevation commands reach their targets
  within a stated time and tolerance;
- limits: with commands far outside the envelope, speed, bank, elevation and
  turn rate stay within it;
- the template method: no FlightModel subclass anywhere in the package overrides
  ``step`` or ``reset`` (models implement the hooks), and one that tries is refused.
"""

from __future__ import annotations

import importlib
import math
import pkgutil
from collections.abc import Callable

import numpy as np
import pytest

import atm_dnf
from atm_dnf.dynamics.base import FlightModel
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import envelope_of_profiles, load_profile
from atm_dnf.state import AZIMUTH, BANK, ELEVATION, Commands, FleetState, wrap_angle

DT = 1.0 / 30.0  # [s] step (the planner/autopilot period)
CRUISE = 50.0  # [m/s] c172p cruise
ORIGIN = LocalFrame(37.62, -122.38, 1500.0)

# Tolerances (both models must meet them; the kinematic one meets them exactly)
COURSE_HOLD_DEG = 0.5  # [deg] course drift in 60 s of straight and level flight
HEIGHT_HOLD_M = 5.0  # [m]
SPEED_HOLD_MPS = 0.5  # [m/s]
SPEED_STEP_TOL_MPS = 0.5  # [m/s] within 25 s of a +5 m/s step (0.3 m/s^2 limit: 16.7 s)
COURSE_STEP_TOL_DEG = 1.0  # [deg] within 10 s after a 90 deg turn command ends
GAMMA_STEP_TOL_DEG = 0.3  # [deg] within 10 s after a +3 deg flight-path command ends
BANK_OVERSHOOT_DEG = 2.0  # [deg] beyond the bank limit, transient
GAMMA_OVERSHOOT_DEG = 0.5  # [deg] beyond the flight-path limits
SPEED_OVERSHOOT_MPS = 1.0  # [m/s] beyond the speed limits
TURN_RATE_OVERSHOOT = 1.1  # [x] 1-s mean turn rate over its limit


def profile():
    return load_profile("c172p")


def make_kinematic(n: int) -> FlightModel:
    return KinematicModel(n, envelope_of_profiles([profile()] * n))


def make_jsbsim(n: int) -> FlightModel:
    profiles = [profile()] * n
    return JSBSimModel(profiles, ORIGIN, envelope_of_profiles(profiles), autopilot_hz=30)


def make_jsbsim_python_autopilot(n: int) -> FlightModel:
    profiles = [profile()] * n
    envelope = envelope_of_profiles(profiles)
    return JSBSimModel(profiles, ORIGIN, envelope, autopilot_hz=30, autopilot_backend="python")


MODELS: dict[str, Callable[[int], FlightModel]] = {
    "kinematic": make_kinematic,
    "jsbsim": make_jsbsim,  # the autopilot as a JSBSim system (the default backend)
    "jsbsim_python_autopilot": make_jsbsim_python_autopilot,
}


@pytest.fixture(params=sorted(MODELS))
def make(request: pytest.FixtureRequest) -> Callable[[int], FlightModel]:
    return MODELS[request.param]


def initial(n: int, azimuth_deg: float = 0.0) -> FleetState:
    pos = np.zeros((n, 3))
    pos[:, 1] = 2000.0 * np.arange(n)  # side by side, 2 km apart
    att = np.zeros((n, 3))
    att[:, AZIMUTH] = math.radians(azimuth_deg)
    return FleetState(pos, att, np.full(n, CRUISE))


def commands(n: int, u: float = CRUISE, el_rate: float = 0.0, az_rate: float = 0.0) -> Commands:
    omega = np.zeros((n, 3))
    omega[:, ELEVATION] = el_rate
    omega[:, AZIMUTH] = az_rate
    return Commands(np.full(n, u), omega)


def fly(
    model: FlightModel, schedule: Callable[[float], Commands], t_end_s: float
) -> list[FleetState]:
    states = []
    for k in range(round(t_end_s / DT)):
        states.append(model.step(schedule(k * DT), DT))
    return states


@pytest.mark.parametrize("n", [1, 3])
def test_shapes(make: Callable[[int], FlightModel], n: int) -> None:
    model = make(n)
    s0 = model.reset(initial(n))
    s1 = model.step(commands(n), DT)
    for s in (s0, s1):
        assert s.position_m.shape == (n, 3)
        assert s.orientation_rad.shape == (n, 3)
        assert s.speed_mps.shape == (n,)
        assert s.active.shape == (n,)
        assert s.position_m.dtype == np.float64
    assert model.last_saturated.shape == (n,)
    with pytest.raises(ValueError, match=r"commands\.u_mps"):
        model.step(commands(n + 1), DT)
    # The reset state is the requested one (JSBSim: to trim accuracy).
    np.testing.assert_allclose(s0.position_m, initial(n).position_m, atol=1e-3)
    np.testing.assert_allclose(s0.speed_mps, CRUISE, atol=1e-6)


def test_determinism(make: Callable[[int], FlightModel]) -> None:
    def run() -> list[FleetState]:
        model = make(2)
        model.reset(initial(2))
        return fly(model, lambda t: commands(2, CRUISE + 2.0, 0.01, 0.03), 10.0)

    a, b = run(), run()
    for sa, sb in zip(a, b, strict=True):
        assert np.array_equal(sa.position_m, sb.position_m)
        assert np.array_equal(sa.orientation_rad, sb.orientation_rad)
        assert np.array_equal(sa.speed_mps, sb.speed_mps)


def test_holds_course_straight_and_level(make: Callable[[int], FlightModel]) -> None:
    model = make(1)
    s0 = model.reset(initial(1, azimuth_deg=60.0))
    states = fly(model, lambda t: commands(1), 60.0)
    az = np.array([s.orientation_rad[0, AZIMUTH] for s in states])
    drift = np.degrees(np.abs(wrap_angle(az - s0.orientation_rad[0, AZIMUTH])))
    assert drift.max() < COURSE_HOLD_DEG
    z = np.array([s.position_m[0, 2] for s in states])
    assert np.abs(z).max() < HEIGHT_HOLD_M
    v = np.array([s.speed_mps[0] for s in states])
    assert np.abs(v - CRUISE).max() < SPEED_HOLD_MPS
    # It went where it was pointed: 60 s at 50 m/s on azimuth 60 deg.
    direction = np.array([math.cos(math.radians(60.0)), math.sin(math.radians(60.0))])
    travelled = states[-1].position_m[0, :2]
    cross = abs(travelled[0] * direction[1] - travelled[1] * direction[0])
    assert cross < 60.0 * CRUISE * math.radians(COURSE_HOLD_DEG)
    assert float(travelled @ direction) == pytest.approx(60.0 * CRUISE, rel=0.01)


def test_speed_step(make: Callable[[int], FlightModel]) -> None:
    model = make(1)
    model.reset(initial(1))
    states = fly(model, lambda t: commands(1, CRUISE + 5.0), 40.0)
    v = np.array([s.speed_mps[0] for s in states])
    t = DT * np.arange(1, len(v) + 1)
    assert np.all(np.abs(v[t >= 25.0] - (CRUISE + 5.0)) < SPEED_STEP_TOL_MPS)
    assert v.max() < CRUISE + 5.0 + SPEED_STEP_TOL_MPS


def test_azimuth_step(make: Callable[[int], FlightModel]) -> None:
    """Command 3 deg/s for 30 s (a 90 deg turn), then hold."""
    model = make(1)
    model.reset(initial(1))
    rate = math.radians(3.0)
    states = fly(model, lambda t: commands(1, az_rate=rate if t < 30.0 else 0.0), 50.0)
    az = np.degrees([s.orientation_rad[0, AZIMUTH] for s in states])
    t = DT * np.arange(1, len(az) + 1)
    assert np.all(np.abs(az[t >= 40.0] - 90.0) < COURSE_STEP_TOL_DEG)
    z = np.array([s.position_m[0, 2] for s in states])
    assert np.abs(z).max() < 4 * HEIGHT_HOLD_M  # a level turn stays (nearly) level


def test_elevation_step(make: Callable[[int], FlightModel]) -> None:
    """Command +1.5 deg/s for 2 s (to +3 deg), then hold."""
    model = make(1)
    model.reset(initial(1))
    rate = math.radians(1.5)
    states = fly(model, lambda t: commands(1, el_rate=rate if t < 2.0 else 0.0), 20.0)
    el = np.degrees([s.orientation_rad[0, ELEVATION] for s in states])
    t = DT * np.arange(1, len(el) + 1)
    assert np.all(np.abs(el[t >= 12.0] - 3.0) < GAMMA_STEP_TOL_DEG)
    v = np.array([s.speed_mps[0] for s in states])
    assert np.abs(v - CRUISE).max() < 2 * SPEED_HOLD_MPS  # the climb costs little speed


def test_envelope_limits_respected(make: Callable[[int], FlightModel]) -> None:
    """Commands far outside the envelope: the flown state stays inside it."""
    model = make(1)
    model.reset(initial(1))
    env = envelope_of_profiles([profile()])

    def wild(t: float) -> Commands:
        phase = int(t // 20.0) % 2
        u = 500.0 if phase == 0 else -100.0
        return commands(1, u, el_rate=2.0 if phase == 0 else -2.0, az_rate=3.0)

    states = fly(model, wild, 80.0)
    v = np.array([s.speed_mps[0] for s in states])
    el = np.array([s.orientation_rad[0, ELEVATION] for s in states])
    bank = np.array([s.orientation_rad[0, BANK] for s in states])
    az = np.unwrap([s.orientation_rad[0, AZIMUTH] for s in states])
    assert v.min() > env.min_speed_mps[0] - SPEED_OVERSHOOT_MPS
    assert v.max() < env.max_speed_mps[0] + SPEED_OVERSHOOT_MPS
    assert el.max() < env.max_climb_rad[0] + math.radians(GAMMA_OVERSHOOT_DEG)
    assert el.min() > -env.max_descent_rad[0] - math.radians(GAMMA_OVERSHOOT_DEG)
    assert np.abs(bank).max() < env.max_bank_rad[0] + math.radians(BANK_OVERSHOOT_DEG)
    per_second = round(1.0 / DT)
    mean_rate = np.abs(az[per_second:] - az[:-per_second])  # [rad per 1 s]
    assert mean_rate.max() < TURN_RATE_OVERSHOOT * env.max_turn_rate_radps[0]
    assert model.last_saturated.all()


def _all_subclasses(cls: type) -> list[type]:
    out = []
    for sub in cls.__subclasses__():
        out += [sub, *_all_subclasses(sub)]
    return out


def test_no_flight_model_overrides_the_template_methods() -> None:
    """Every module of the package imported, every FlightModel subclass found:
    none defines ``step`` or ``reset``; each implements ``_advance``."""
    for info in pkgutil.walk_packages(atm_dnf.__path__, "atm_dnf."):
        if not info.name.endswith("__main__"):
            importlib.import_module(info.name)
    subclasses = _all_subclasses(FlightModel)
    names = {cls.__qualname__ for cls in subclasses}
    assert {"KinematicModel", "JSBSimModel", "RecordingKinematicModel"} <= names
    for cls in subclasses:
        assert cls.step is FlightModel.step, cls
        assert cls.reset is FlightModel.reset, cls
        assert cls._advance is not FlightModel._advance, cls


def test_a_model_that_overrides_step_is_refused() -> None:
    with pytest.raises(TypeError, match=r"overrides FlightModel\.step"):

        class Bypass(KinematicModel):
            def step(self, commands: Commands, dt_s: float) -> FleetState:  # type: ignore[misc]
                return self.state
