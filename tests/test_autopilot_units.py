"""The autopilot's control laws on small linear plant models (no JSBSim).

Plants (all integrated with explicit Euler at the autopilot period or finer):

- first order      y' = (K u - y) / tau
- roll             p' = -p / tau_r + L (aileron - trim),  phi' = p
- pitch            q' = -c q - M elevator (+elevator = nose down), theta' = q,
                   gamma' = (theta - alpha_trim - gamma) / tau_g
- speed            V' = a (throttle - throttle_trim) - d (V - V0) - g (sin gamma - sin gamma0)
- course           chi' = g tan(phi) / V
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot import (
    AirframeState,
    Autopilot,
    AutopilotGains,
    AutopilotLimits,
    Targets,
    TrimPoint,
)
from autopilot.lateral import LateralController
from autopilot.longitudinal import LongitudinalController
from autopilot.pid import PID, RateLimiter, clip, wrap_pi
from autopilot.reference import Reference

G = 9.80665
DT = 1.0 / 30.0  # [s] autopilot period

GAINS = AutopilotGains(
    speed_kp=0.15,
    speed_ki=0.04,
    throttle_per_sin_gamma=2.0,
    throttle_per_load_factor=0.0,
    course_gain_ps=0.5,
    bank_kp=3.5,
    bank_ki=0.2,
    bank_kd=0.7,
    gamma_kp=1.5,
    gamma_ki=0.5,
    pitch_kp=5.0,
    pitch_ki=1.0,
    pitch_kd=1.2,
    pitch_per_load_factor_rad=0.0,
    beta_k=0.0,
    yaw_damper_k=0.0,
)
LIMITS = AutopilotLimits(
    min_speed_mps=33.0,
    max_speed_mps=58.0,
    max_accel_mps2=0.3,
    max_bank_rad=math.radians(30.0),
    max_roll_rate_radps=math.radians(15.0),
    max_turn_rate_radps=math.radians(5.5),
    max_climb_rad=math.radians(4.5),
    max_descent_rad=math.radians(5.0),
    max_elevation_rate_radps=math.radians(2.0),
)
TRIM = TrimPoint(speed_mps=50.0, gamma_rad=0.0, alpha_rad=0.02, throttle=0.6)


def airframe(**kw: float) -> AirframeState:
    base = dict(
        north_m=0.0,
        east_m=0.0,
        down_m=0.0,
        airspeed_mps=50.0,
        gamma_rad=0.0,
        course_rad=0.0,
        bank_rad=0.0,
        pitch_rad=0.02,
        p_radps=0.0,
        q_radps=0.0,
        r_radps=0.0,
        alpha_rad=0.02,
        beta_rad=0.0,
    )
    base.update(kw)
    return AirframeState(**base)


# --- building blocks ----------------------------------------------------------------------


def test_clip_and_wrap() -> None:
    assert clip(5.0, -1.0, 1.0) == 1.0 and clip(-5.0, -1.0, 1.0) == -1.0
    for a in np.linspace(-20.0, 20.0, 101):
        w = wrap_pi(float(a))
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
    assert wrap_pi(-math.pi) == pytest.approx(math.pi)


def first_order_run(pid: PID, setpoint: float, t_end: float, k: float = 2.0, tau: float = 1.0):
    y, ys, us = 0.0, [], []
    for _ in range(round(t_end / DT)):
        u = pid.update(setpoint - y, DT)
        for _ in range(4):  # plant at 4x the controller rate
            y += (k * u - y) / tau * (DT / 4)
        ys.append(y)
        us.append(u)
    return np.array(ys), np.array(us)


def test_pi_step_settles_on_first_order_plant() -> None:
    pid = PID(kp=1.0, ki=1.0, kd=0.0, out_min=-10.0, out_max=10.0)
    ys, _ = first_order_run(pid, 1.0, 15.0)
    settle_tol = 0.02  # 2 % band
    assert abs(ys[-1] - 1.0) < 1e-3
    t_settle = DT * (1 + np.max(np.flatnonzero(np.abs(ys - 1.0) > settle_tol)))
    assert t_settle < 5.0


def test_no_windup_overshoot_after_saturation() -> None:
    """A step far beyond what the saturated actuator gives at first: the output
    saturates, and the anti-windup keeps the overshoot small once it recovers."""
    limit = 0.7  # the plant can reach 1.4, the set point is 1.2
    windup_free = PID(kp=1.0, ki=2.0, kd=0.0, out_min=-limit, out_max=limit)
    ys, us = first_order_run(windup_free, 1.2, 30.0)
    assert np.all(np.abs(us) <= limit + 1e-12)
    assert np.max(us) == pytest.approx(limit)  # it did saturate
    overshoot_tol = 0.02  # [fraction of the set point]
    assert np.max(ys) < 1.2 * (1 + overshoot_tol)
    assert abs(ys[-1] - 1.2) < 1e-3
    # Without anti-windup (no output limits, clip afterwards) the same loop overshoots more.
    naive = PID(kp=1.0, ki=2.0, kd=0.0, out_min=-math.inf, out_max=math.inf)
    y, peak = 0.0, 0.0
    for _ in range(round(30.0 / DT)):
        u = clip(naive.update(1.2 - y, DT), -limit, limit)
        for _ in range(4):
            y += (2.0 * u - y) * (DT / 4)
        peak = max(peak, y)
    assert peak > np.max(ys) + 0.02


def test_integration_band_freezes_integrator_on_large_errors() -> None:
    pid = PID(kp=0.0, ki=1.0, kd=0.0, out_min=-10, out_max=10, integration_band=0.1)
    pid.update(1.0, 1.0)
    assert pid.integral == 0.0
    pid.update(0.05, 1.0)
    assert pid.integral == pytest.approx(0.05)


def test_rate_limiter_respects_its_rate() -> None:
    lim = RateLimiter(max_rate=2.0, value=0.0)
    values = [lim.update(10.0, 0.1) for _ in range(100)]
    assert np.max(np.abs(np.diff([0.0, *values]))) <= 0.2 + 1e-12
    assert values[-1] == pytest.approx(10.0)


# --- reference ----------------------------------------------------------------------------


def test_reference_clips_rates_before_integrating() -> None:
    ref = Reference(LIMITS)
    state = airframe()
    ref.reset(state)
    for _ in range(30):
        out = ref.update(Targets(50.0, 1.0, 1.0), state, DT)
    assert out.saturated
    assert out.gamma_rad == pytest.approx(
        min(30 * DT * LIMITS.max_elevation_rate_radps, 4.5 * math.pi / 180)
    )
    # The leash holds the course reference within max_course_error of the actual course.
    assert abs(out.course_rad) <= LIMITS.max_course_error_rad + 1e-12
    for _ in range(300):
        out = ref.update(Targets(500.0, 1.0, -1.0), state, DT)
    assert out.gamma_rad <= LIMITS.max_climb_rad + 1e-12
    assert out.speed_mps <= LIMITS.max_speed_mps + 1e-12


def test_reference_speed_moves_at_the_acceleration_limit() -> None:
    ref = Reference(LIMITS)
    ref.reset(airframe())
    speeds = [ref.update(Targets(55.0, 0.0, 0.0), airframe(), DT).speed_mps for _ in range(120)]
    assert np.max(np.diff([50.0, *speeds])) <= LIMITS.max_accel_mps2 * DT + 1e-12
    assert speeds[-1] == pytest.approx(50.0 + 120 * DT * 0.3)


# --- bank loop on a roll plant -------------------------------------------------------------


def roll_run(
    lat: LateralController, bank_cmd: float, t_end: float, tau_r: float = 0.5, gain: float = 3.0
):
    phi, p, phis = 0.0, 0.0, []
    lat.reset(0.0)
    for _ in range(round(t_end / DT)):
        ail, _ = lat.surfaces(bank_cmd, airframe(bank_rad=phi, p_radps=p), DT)
        assert -1.0 <= ail <= 1.0
        for _ in range(4):
            p += (-p / tau_r + gain * ail) * (DT / 4)
            phi += p * (DT / 4)
        phis.append(phi)
    return np.array(phis)


def test_bank_step_settles() -> None:
    lat = LateralController(GAINS, LIMITS)
    phis = roll_run(lat, math.radians(20.0), 10.0)
    tol = math.radians(0.5)
    assert abs(phis[-1] - math.radians(20.0)) < tol
    late = np.flatnonzero(np.abs(phis - math.radians(20.0)) > tol)
    assert DT * (1 + late.max()) < 3.0
    assert np.max(phis) < math.radians(20.0) + math.radians(2.0)  # overshoot < 2 deg


def test_bank_target_is_coordinated_limited_and_rate_limited() -> None:
    lat = LateralController(GAINS, LIMITS)
    lat.reset(0.0)
    state = airframe()
    # A feasible course rate gives the coordinated-turn bank atan(V chi_dot / g).
    chi_dot = math.radians(3.0)
    for _ in range(200):
        bank = lat.bank_target(0.0, chi_dot, 0.0, state, DT)
    assert bank == pytest.approx(math.atan(50.0 * chi_dot / G), rel=1e-9)
    # An infeasible one: bank limit and roll-rate limit hold at every step.
    lat.reset(0.0)
    banks = [lat.bank_target(0.0, 1.0, 0.0, state, DT) for _ in range(200)]
    assert max(banks) <= LIMITS.max_bank_rad + 1e-12
    assert np.max(np.abs(np.diff([0.0, *banks]))) <= LIMITS.max_roll_rate_radps * DT + 1e-12
    assert lat.envelope_limited


# --- longitudinal loops ---------------------------------------------------------------------


class PointMass:
    """Linear longitudinal + course plant used with the full autopilot."""

    def __init__(self) -> None:
        self.v, self.gamma, self.theta, self.q = 50.0, 0.0, 0.02, 0.0
        self.phi, self.p, self.chi = 0.0, 0.0, 0.0
        self.n, self.e, self.d = 0.0, 0.0, 0.0

    def state(self) -> AirframeState:
        return AirframeState(
            self.n,
            self.e,
            self.d,
            self.v,
            self.gamma,
            wrap_pi(self.chi),
            self.phi,
            self.theta,
            self.p,
            self.q,
            0.0,
            self.theta - self.gamma,
            0.0,
        )

    def advance(self, elevator: float, aileron: float, throttle: float, dt: float) -> None:
        for _ in range(4):
            h = dt / 4
            self.q += (-2.0 * self.q - 8.0 * elevator) * h
            self.theta += self.q * h
            self.gamma += (self.theta - 0.02 - self.gamma) / 0.8 * h
            self.v += (
                2.0 * (throttle - 0.6) - 0.05 * (self.v - 50.0) - G * math.sin(self.gamma)
            ) * h
            self.p += (-self.p / 0.5 + 3.0 * aileron) * h
            self.phi += self.p * h
            self.chi += G * math.tan(self.phi) / self.v * h
            self.n += self.v * math.cos(self.gamma) * math.cos(self.chi) * h
            self.e += self.v * math.cos(self.gamma) * math.sin(self.chi) * h
            self.d -= self.v * math.sin(self.gamma) * h


def fly_plant(targets_of_t, t_end: float, gains: AutopilotGains = GAINS):
    plant = PointMass()
    ap = Autopilot(gains, LIMITS, TRIM)
    ap.reset(plant.state())
    log = []
    for k in range(round(t_end / DT)):
        tg = targets_of_t(k * DT)
        out = ap.update(tg, plant.state(), DT)
        assert -1.0 <= out.elevator <= 1.0 and -1.0 <= out.aileron <= 1.0
        assert 0.0 <= out.throttle <= 1.0 and -1.0 <= out.rudder <= 1.0
        plant.advance(out.elevator, out.aileron, out.throttle, DT)
        d = ap.diagnostics
        log.append(
            (
                plant.v,
                plant.gamma,
                plant.chi,
                plant.phi,
                d.speed_ref_mps,
                d.gamma_ref_rad,
                d.course_ref_rad,
                d.bank_cmd_rad,
                plant.theta,
            )
        )
    return np.array(log)


def test_speed_step_reaches_target_without_overshoot() -> None:
    log = fly_plant(lambda t: Targets(55.0, 0.0, 0.0), 60.0)
    v = log[:, 0]
    assert abs(v[-1] - 55.0) < 0.1  # [m/s]
    assert np.max(v) < 55.0 + 0.5
    # The reference ramps at the acceleration limit: 5 m/s in 16.7 s.
    assert log[round(10.0 / DT), 4] == pytest.approx(53.0, abs=0.05)


def test_flight_path_step_tracks_and_respects_limits() -> None:
    log = fly_plant(lambda t: Targets(50.0, math.radians(2.0) if t < 1.5 else 0.0, 0.0), 40.0)
    gamma = log[:, 1]
    assert abs(gamma[-1] - math.radians(3.0)) < math.radians(0.1)
    assert np.max(gamma) < LIMITS.max_climb_rad + math.radians(0.3)
    # A climb command far beyond the limit: flight path saturates at max_climb.
    log = fly_plant(lambda t: Targets(50.0, 1.0, 0.0), 40.0)
    assert np.max(log[:, 5]) <= LIMITS.max_climb_rad + 1e-12
    assert abs(log[-1, 1] - LIMITS.max_climb_rad) < math.radians(0.2)
    assert np.max(np.abs(log[:, 8])) <= LIMITS.max_pitch_rad + 1e-9


def test_turn_tracks_course_reference_and_never_reverses() -> None:
    """A constant course rate 10x the limit: the turn is flown at the limit, the
    course increases monotonically past 180 deg (no reversal), bank stays limited."""
    log = fly_plant(lambda t: Targets(50.0, 0.0, 10 * LIMITS.max_turn_rate_radps), 60.0)
    chi = log[:, 2]
    assert chi[-1] > math.radians(200.0)
    assert np.all(np.diff(chi[round(3.0 / DT) :]) > 0.0)
    assert np.max(np.abs(log[:, 7])) <= LIMITS.max_bank_rad + 1e-12
    # A feasible turn is tracked: course error against the reference stays small.
    log = fly_plant(lambda t: Targets(50.0, 0.0, math.radians(3.0)), 60.0)
    err = np.degrees([wrap_pi(a - b) for a, b in zip(log[:, 2], log[:, 6], strict=True)])
    course_tol_deg = 1.0
    assert np.max(np.abs(err[round(10.0 / DT) :])) < course_tol_deg


def test_position_feedback_removes_cross_track_offset() -> None:
    """Start 100 m right of the reference path: position feedback flies back onto it."""
    gains = replace(GAINS, position_feedback=True, cross_track_time_s=8.0)
    plant = PointMass()
    ap = Autopilot(gains, LIMITS, TRIM)
    ap.reset(plant.state())
    plant.e = 100.0  # displaced after the reference was initialised
    cross = []
    for _ in range(round(90.0 / DT)):
        out = ap.update(Targets(50.0, 0.0, 0.0), plant.state(), DT)
        plant.advance(out.elevator, out.aileron, out.throttle, DT)
        cross.append(ap.diagnostics.cross_track_m)
    assert cross[0] == pytest.approx(100.0, abs=1.0)
    assert abs(cross[-1]) < 2.0  # [m]
    # Without it the offset stays.
    plant = PointMass()
    ap = Autopilot(GAINS, LIMITS, TRIM)
    ap.reset(plant.state())
    plant.e = 100.0
    for _ in range(round(90.0 / DT)):
        out = ap.update(Targets(50.0, 0.0, 0.0), plant.state(), DT)
        plant.advance(out.elevator, out.aileron, out.throttle, DT)
    assert plant.e == pytest.approx(100.0, abs=5.0)


def test_longitudinal_outputs_stay_in_actuator_range() -> None:
    lon = LongitudinalController(GAINS, LIMITS, TRIM)
    for gamma_t in np.linspace(-1.0, 1.0, 21):
        for v in (20.0, 50.0, 90.0):
            s = airframe(airspeed_mps=v, gamma_rad=-float(gamma_t), pitch_rad=-float(gamma_t))
            assert -1.0 <= lon.elevator(float(gamma_t), s, DT) <= 1.0
            assert 0.0 <= lon.throttle(50.0, float(gamma_t), s, DT) <= 1.0


def test_speed_protection_trades_climb_for_airspeed() -> None:
    """A plant that cannot sustain the commanded climb (throttle authority removed):
    with speed protection the
    flight path gives way and the airspeed stays above 0.95 of the minimum."""

    class WeakEngine(PointMass):
        def advance(self, elevator: float, aileron: float, throttle: float, dt: float) -> None:
            super().advance(elevator, aileron, 0.6, dt)  # throttle has no effect
            self.v -= 1.5 * dt  # and drag is higher: no climb is sustainable at 33 m/s

    plant = WeakEngine()
    ap = Autopilot(GAINS, LIMITS, TRIM)
    ap.reset(plant.state())
    speeds, gammas = [], []
    for k in range(round(120.0 / DT)):
        out = ap.update(
            Targets(LIMITS.min_speed_mps, 1.0 if k * DT < 5.0 else 0.0, 0.0), plant.state(), DT
        )
        plant.advance(out.elevator, out.aileron, out.throttle, DT)
        speeds.append(plant.v)
        gammas.append(plant.gamma)
    assert min(speeds) > 0.95 * LIMITS.min_speed_mps - 0.5
    assert gammas[-1] < 0.5 * LIMITS.max_climb_rad  # it had to give up most of the climb
    assert ap.diagnostics.envelope_saturated
