"""The reference trajectory the autopilot tracks: the commanded rates, integrated.

The planner commands rates (the paper's omega2, omega3) and a speed. The
reference angles are their integrals, started at the aircraft's own angles.
Every target is clipped to the envelope *before* it is integrated (an
infeasible turn-rate command otherwise builds a course error that wraps past
180 deg and reverses the turn), and each reference is kept on a leash of the
measured value. With position feedback the reference also carries a point
moving along the reference velocity, slid along its own track to the
aircraft's abeam position so that only cross-track and vertical errors remain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.pid import clip, wrap_pi
from autopilot.types import AirframeState, AutopilotLimits, Targets


@dataclass(slots=True)
class ReferenceState:
    """Integrated references (one aircraft).

    Attributes
    ----------
    speed_mps, gamma_rad, course_rad : float
        Rate-limited speed reference, flight-path and course references.
    gamma_rate_radps, course_rate_radps : float
        The clipped rates that were integrated in the last update.
    north_m, east_m, down_m : float
        Reference point (position feedback only).
    saturated : bool
        True if any envelope clip (speed range, acceleration, rate, flight-path
        range) or leash changed a target in the last update.
    """

    speed_mps: float = 0.0
    gamma_rad: float = 0.0
    course_rad: float = 0.0
    gamma_rate_radps: float = 0.0
    course_rate_radps: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    saturated: bool = False


class Reference:
    """Integrates clipped targets into reference speed, angles and path point.

    Parameters
    ----------
    limits : AutopilotLimits
        Envelope limits applied before integration.
    track_position : bool
        Also integrate the reference path point (needed by position feedback only).
    """

    def __init__(self, limits: AutopilotLimits, track_position: bool = True) -> None:
        self.limits = limits
        self.track_position = track_position
        self.state = ReferenceState()

    def reset(self, airframe: AirframeState) -> None:
        """Start the references at the measured state."""
        lim = self.limits
        self.state = ReferenceState(
            speed_mps=clip(airframe.airspeed_mps, lim.min_speed_mps, lim.max_speed_mps),
            gamma_rad=clip(airframe.gamma_rad, -lim.max_descent_rad, lim.max_climb_rad),
            course_rad=airframe.course_rad,
            north_m=airframe.north_m,
            east_m=airframe.east_m,
            down_m=airframe.down_m,
        )

    def update(self, targets: Targets, airframe: AirframeState, dt_s: float) -> ReferenceState:
        """Advance the references by ``dt_s`` under ``targets``; returns the new state."""
        lim = self.limits
        ref = self.state
        saturated = False
        # Speed: clip to the envelope, then move at no more than the acceleration limit.
        v_target = clip(targets.speed_mps, lim.min_speed_mps, lim.max_speed_mps)
        saturated |= v_target != targets.speed_mps
        dv_max = lim.max_accel_mps2 * dt_s
        dv = clip(v_target - ref.speed_mps, -dv_max, dv_max)
        saturated |= abs(v_target - ref.speed_mps) > dv_max
        speed = ref.speed_mps + dv
        # Flight-path angle: rate limit, then angle limits. Near an angle limit the
        # allowed rate toward it shrinks (first-order approach with time constant
        # gamma_soft_limit_s, never below a tenth of the rate limit), so that an
        # aircraft lagging its reference does not overshoot the limit when the
        # reference stops there.
        max_rate = lim.max_elevation_rate_radps
        tau = lim.gamma_soft_limit_s
        up = clip((lim.max_climb_rad - ref.gamma_rad) / tau, 0.1 * max_rate, max_rate)
        down = clip((lim.max_descent_rad + ref.gamma_rad) / tau, 0.1 * max_rate, max_rate)
        g_rate = clip(targets.gamma_rate_radps, -down, up)
        gamma = clip(ref.gamma_rad + g_rate * dt_s, -lim.max_descent_rad, lim.max_climb_rad)
        saturated |= g_rate != targets.gamma_rate_radps
        g_rate_eff = (gamma - ref.gamma_rad) / dt_s
        # Leash on the measured flight-path angle.
        g_err = gamma - airframe.gamma_rad
        if abs(g_err) > lim.max_gamma_error_rad:
            gamma = airframe.gamma_rad + math.copysign(lim.max_gamma_error_rad, g_err)
            saturated = True
        # Course: rate limit and leash on the measured course.
        c_rate = clip(targets.course_rate_radps, -lim.max_turn_rate_radps, lim.max_turn_rate_radps)
        saturated |= c_rate != targets.course_rate_radps
        course = wrap_pi(ref.course_rad + c_rate * dt_s)
        c_err = wrap_pi(course - airframe.course_rad)
        if abs(c_err) > lim.max_course_error_rad:
            course = wrap_pi(airframe.course_rad + math.copysign(lim.max_course_error_rad, c_err))
            saturated = True
        # Reference point: advance along the reference velocity, then slide it along
        # its own track to abeam the aircraft (along-track error is the speed loop's job).
        north, east, down = ref.north_m, ref.east_m, ref.down_m
        if self.track_position:
            cg, sg = math.cos(ref.gamma_rad), math.sin(ref.gamma_rad)
            cc, sc = math.cos(ref.course_rad), math.sin(ref.course_rad)
            north += ref.speed_mps * cg * cc * dt_s
            east += ref.speed_mps * cg * sc * dt_s
            down -= ref.speed_mps * sg * dt_s
            along = (airframe.north_m - north) * cc + (airframe.east_m - east) * sc
            north += along * cc
            east += along * sc
            down -= along * math.tan(ref.gamma_rad)
        self.state = ReferenceState(
            speed_mps=speed,
            gamma_rad=gamma,
            course_rad=course,
            gamma_rate_radps=g_rate_eff,
            course_rate_radps=c_rate,
            north_m=north,
            east_m=east,
            down_m=down,
            saturated=saturated,
        )
        return self.state

    def path_errors(self, airframe: AirframeState) -> tuple[float, float]:
        """Cross-track error (positive right of the reference track) and height
        error (positive below the reference) [m]."""
        ref = self.state
        dn = airframe.north_m - ref.north_m
        de = airframe.east_m - ref.east_m
        cross = -dn * math.sin(ref.course_rad) + de * math.cos(ref.course_rad)
        below = airframe.down_m - ref.down_m
        return cross, below
