"""The compiled fleet laws (atm_dnf/dynamics/autopilot_kernels.py) equal the readable
:mod:`autopilot` package, their oracle.

On seeded random gains, limits, trims, airframe states and targets, chosen to reach
every branch (envelope and actuator saturations, course errors across +-pi, the
speed protection below and above the speed range, position feedback on and off,
integrators against their limits), both are stepped side by side for several
updates and compared: surface commands, diagnostics and the controller state
(references, reference point, bank-command limiter, four integrators).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from atm_dnf.dynamics import autopilot_kernels as ak
from autopilot import (
    AirframeState,
    Autopilot,
    AutopilotGains,
    AutopilotLimits,
    Targets,
    TrimPoint,
)

#: Largest difference allowed between the kernels and the package (normalised
#: commands, m/s, rad and m alike): the same operations in the same order.
EQUAL_TOL = 1e-12
N_CASES = 1200  # random aircraft
N_UPDATES = 6  # updates of each
DT_S = 1.0 / 30.0


def random_setup(rng: np.random.Generator) -> tuple[AutopilotGains, AutopilotLimits, TrimPoint]:
    """Gains, limits and trim in (and beyond) the ranges of the shipped profiles."""
    u = rng.uniform
    gains = AutopilotGains(
        speed_kp=u(0.02, 0.3),
        speed_ki=u(0.0, 0.1),
        throttle_per_sin_gamma=u(0.5, 4.0),
        throttle_per_load_factor=u(0.0, 0.5),
        course_gain_ps=u(0.1, 1.0),
        bank_kp=u(0.5, 5.0),
        bank_ki=u(0.0, 1.0),
        bank_kd=u(0.0, 1.5),
        gamma_kp=u(0.5, 3.0),
        gamma_ki=u(0.0, 1.0),
        pitch_kp=u(1.0, 8.0),
        pitch_ki=u(0.0, 2.0),
        pitch_kd=u(0.0, 2.0),
        pitch_per_load_factor_rad=u(0.0, 0.1),
        beta_k=u(0.0, 2.0),
        yaw_damper_k=u(0.0, 2.0),
        position_feedback=bool(rng.integers(2)),
        cross_track_time_s=u(5.0, 60.0),
        vertical_track_time_s=u(5.0, 60.0),
    )
    min_speed = u(25.0, 120.0)
    limits = AutopilotLimits(
        min_speed_mps=min_speed,
        max_speed_mps=min_speed * u(1.3, 2.5),
        max_accel_mps2=u(0.2, 2.0),
        max_bank_rad=math.radians(u(15.0, 45.0)),
        max_roll_rate_radps=math.radians(u(3.0, 20.0)),
        max_turn_rate_radps=math.radians(u(1.0, 8.0)),
        max_climb_rad=math.radians(u(2.0, 8.0)),
        max_descent_rad=math.radians(u(2.0, 8.0)),
        max_elevation_rate_radps=math.radians(u(0.5, 4.0)),
        max_pitch_rad=math.radians(u(10.0, 25.0)),
        min_pitch_rad=-math.radians(u(10.0, 20.0)),
        max_course_error_rad=math.radians(u(10.0, 60.0)),
        max_gamma_error_rad=math.radians(u(2.0, 8.0)),
        max_path_correction_rad=math.radians(u(5.0, 30.0)),
        gamma_soft_limit_s=u(0.5, 3.0),
        speed_protection_fraction=u(0.02, 0.1),
    )
    trim = TrimPoint(
        speed_mps=u(limits.min_speed_mps, limits.max_speed_mps),
        gamma_rad=u(-0.05, 0.05),
        alpha_rad=u(0.0, 0.1),
        throttle=u(0.2, 0.9),
        elevator=u(-0.2, 0.2),
        aileron=u(-0.05, 0.05),
        rudder=u(-0.05, 0.05),
    )
    return gains, limits, trim


def random_airframe(
    rng: np.random.Generator, limits: AutopilotLimits, near: AirframeState | None = None
) -> AirframeState:
    """A state anywhere in (and beyond) the envelope: speeds below the minimum and above
    the maximum (speed protection), courses near +-pi, large banks and rates; ``near``:
    a small random move from a previous state (so the integrators and leashes build up)."""
    u = rng.uniform
    if near is not None and rng.random() < 0.7:
        return AirframeState(
            north_m=near.north_m + u(-30.0, 30.0),
            east_m=near.east_m + u(-30.0, 30.0),
            down_m=near.down_m + u(-5.0, 5.0),
            airspeed_mps=near.airspeed_mps + u(-1.0, 1.0),
            gamma_rad=near.gamma_rad + u(-0.01, 0.01),
            course_rad=math.remainder(near.course_rad + u(-0.05, 0.05), 2.0 * math.pi),
            bank_rad=near.bank_rad + u(-0.05, 0.05),
            pitch_rad=near.pitch_rad + u(-0.02, 0.02),
            p_radps=u(-0.3, 0.3),
            q_radps=u(-0.2, 0.2),
            r_radps=u(-0.2, 0.2),
            alpha_rad=u(-0.05, 0.2),
            beta_rad=u(-0.1, 0.1),
        )
    course = u(-math.pi, math.pi) if rng.random() < 0.6 else math.copysign(math.pi, u(-1, 1))
    if rng.random() < 0.3:  # just across the wrap
        course = math.copysign(math.pi - u(0.0, 0.02), course)
    speed_choice = rng.random()
    if speed_choice < 0.2:  # below the minimum: speed protection, climb side
        airspeed = limits.min_speed_mps * u(0.85, 1.0)
    elif speed_choice < 0.4:  # above the maximum: speed protection, descent side
        airspeed = limits.max_speed_mps * u(1.0, 1.15)
    else:
        airspeed = u(limits.min_speed_mps, limits.max_speed_mps)
    if rng.random() < 0.02:
        airspeed = u(0.0, 1.5)  # below the 1 m/s floor of the laws
    return AirframeState(
        north_m=u(-5000.0, 5000.0),
        east_m=u(-5000.0, 5000.0),
        down_m=u(-3000.0, 0.0),
        airspeed_mps=airspeed,
        gamma_rad=u(-0.2, 0.2),
        course_rad=course,
        bank_rad=u(-1.2, 1.2),
        pitch_rad=u(-0.4, 0.4),
        p_radps=u(-0.5, 0.5),
        q_radps=u(-0.3, 0.3),
        r_radps=u(-0.3, 0.3),
        alpha_rad=u(-0.05, 0.25),
        beta_rad=u(-0.2, 0.2),
    )


def calm_airframe(rng: np.random.Generator, ap: Autopilot, trim: TrimPoint) -> AirframeState:
    """A state on the autopilot's own references, give or take a little (no limit hit)."""
    u = rng.uniform
    ref = ap.reference.state
    return AirframeState(
        north_m=ref.north_m + u(-1.0, 1.0),
        east_m=ref.east_m + u(-1.0, 1.0),
        down_m=ref.down_m + u(-1.0, 1.0),
        airspeed_mps=ref.speed_mps + u(-0.01, 0.01),
        gamma_rad=ref.gamma_rad + u(-1e-4, 1e-4),
        course_rad=math.remainder(ref.course_rad + u(-1e-4, 1e-4), 2.0 * math.pi),
        bank_rad=ap.lateral.bank_command.value + u(-1e-4, 1e-4),
        pitch_rad=ref.gamma_rad + trim.alpha_rad + u(-1e-3, 1e-3),
        p_radps=u(-1e-3, 1e-3),
        q_radps=u(-1e-3, 1e-3),
        r_radps=u(-1e-3, 1e-3),
        alpha_rad=trim.alpha_rad,
        beta_rad=u(-1e-3, 1e-3),
    )


def random_targets(rng: np.random.Generator, ap: Autopilot, calm: bool) -> Targets:
    """Targets inside and far outside the envelope (every clip and leash); ``calm``:
    well inside, near the references."""
    u = rng.uniform
    limits = ap.limits
    if calm:
        return Targets(
            speed_mps=ap.reference.state.speed_mps + u(-1e-3, 1e-3),
            gamma_rate_radps=u(-0.01, 0.01) * limits.max_elevation_rate_radps,
            course_rate_radps=u(-0.01, 0.01) * limits.max_turn_rate_radps,
        )
    return Targets(
        speed_mps=u(0.5 * limits.min_speed_mps, 1.5 * limits.max_speed_mps),
        gamma_rate_radps=u(-3.0, 3.0) * limits.max_elevation_rate_radps,
        course_rate_radps=u(-3.0, 3.0) * limits.max_turn_rate_radps,
    )


def oracle_state(ap: Autopilot) -> list[float]:
    """The package's controller state in the kernels' S_* order."""
    ref = ap.reference.state
    return [
        ref.speed_mps,
        ref.gamma_rad,
        ref.course_rad,
        ref.gamma_rate_radps,
        ref.course_rate_radps,
        ref.north_m,
        ref.east_m,
        ref.down_m,
        ap.lateral.bank_command.value,
        ap.lateral.bank_pid.integral,
        ap.longitudinal.gamma_pid.integral,
        ap.longitudinal.pitch_pid.integral,
        ap.longitudinal.speed_pid.integral,
    ]


def oracle_diagnostics(ap: Autopilot) -> list[float]:
    d = ap.diagnostics
    return [
        d.speed_ref_mps,
        d.gamma_ref_rad,
        d.course_ref_rad,
        d.bank_cmd_rad,
        d.cross_track_m,
        d.height_error_m,
        float(d.envelope_saturated),
        float(d.control_saturated),
    ]


def fly_both(seed: int) -> dict[str, float]:
    """Step N_CASES random aircraft N_UPDATES times through both; worst differences
    and how often each branch was taken."""
    rng = np.random.default_rng(seed)
    setups = [random_setup(rng) for _ in range(N_CASES)]
    oracles = [Autopilot(*s) for s in setups]
    fleet = ak.FleetAutopilot.of(setups)
    airframes = [random_airframe(rng, s[1]) for s in setups]
    calm = rng.random(N_CASES) < 0.4  # aircraft that fly on their references
    airframes = [
        replace(
            a, airspeed_mps=s[2].speed_mps, bank_rad=0.0, pitch_rad=a.gamma_rad + s[2].alpha_rad
        )
        if c
        else a
        for a, s, c in zip(airframes, setups, calm, strict=True)
    ]
    for ap, a in zip(oracles, airframes, strict=True):
        ap.reset(a)
    fleet.reset(np.array([ak.airframe_row(a) for a in airframes]))
    worst = {"commands": 0.0, "diagnostics": 0.0, "state": 0.0}
    counts = {"envelope": 0, "control": 0, "protected_low": 0, "protected_high": 0}
    assert np.abs(fleet.state - [oracle_state(ap) for ap in oracles]).max() == 0.0
    for _ in range(N_UPDATES):
        airframes = [
            calm_airframe(rng, ap, s[2]) if c else random_airframe(rng, s[1], a)
            for s, a, ap, c in zip(setups, airframes, oracles, calm, strict=True)
        ]
        targets = [random_targets(rng, ap, c) for ap, c in zip(oracles, calm, strict=True)]
        want = [ap.update(t, a, DT_S) for ap, t, a in zip(oracles, targets, airframes, strict=True)]
        got = fleet.update(
            np.array([[t.speed_mps, t.gamma_rate_radps, t.course_rate_radps] for t in targets]),
            np.array([ak.airframe_row(a) for a in airframes]),
            DT_S,
        )
        want_commands = np.array([[c.elevator, c.aileron, c.rudder, c.throttle] for c in want])
        worst["commands"] = max(worst["commands"], float(np.abs(got - want_commands).max()))
        want_diag = np.array([oracle_diagnostics(ap) for ap in oracles])
        worst["diagnostics"] = max(
            worst["diagnostics"], float(np.abs(fleet.diagnostics - want_diag).max())
        )
        want_state = np.array([oracle_state(ap) for ap in oracles])
        worst["state"] = max(worst["state"], float(np.abs(fleet.state - want_state).max()))
        counts["envelope"] += int(want_diag[:, ak.D_ENVELOPE_SATURATED].sum())
        counts["control"] += int(want_diag[:, ak.D_CONTROL_SATURATED].sum())
        for (_, lim, _), a in zip(setups, airframes, strict=True):
            counts["protected_low"] += a.airspeed_mps < lim.min_speed_mps
            counts["protected_high"] += a.airspeed_mps > lim.max_speed_mps
    return {**worst, **counts}


@pytest.mark.parametrize("seed", [1, 2])
def test_kernels_equal_the_autopilot_package(seed: int) -> None:
    result = fly_both(seed)
    for key in ("commands", "diagnostics", "state"):
        assert result[key] <= EQUAL_TOL, (key, result[key])
    updates = N_CASES * N_UPDATES
    # Every kind of limit was reached many times, and not always.
    for key in ("envelope", "control", "protected_low", "protected_high"):
        assert 0.02 * updates < result[key] < updates, (key, result[key])
