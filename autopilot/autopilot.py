"""The complete autopilot of one aircraft: targets + airframe state -> surface commands.

Order of one update (at the autopilot rate):

1. :class:`~autopilot.reference.Reference` clips the targets to the envelope and
   integrates them into speed, flight-path and course references (and a
   reference path point).
2. With position feedback, the cross-track and height errors against that
   point become course and flight-path corrections with time constants
   ``cross_track_time_s`` / ``vertical_track_time_s`` (3-4 times slower than
   the heading loop, so the loops do not fight).
3. :class:`~autopilot.lateral.LateralController` turns the course reference into
   a coordinated-turn bank command and aileron/rudder commands.
4. :class:`~autopilot.longitudinal.LongitudinalController` turns the flight-path
   reference into elevator and the speed reference into throttle.

The paper's bank rate omega1 is not used: a fixed-wing aircraft's bank is
slaved to its turn rate (coordinated turn), so bank is an output here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.lateral import LateralController
from autopilot.longitudinal import LongitudinalController
from autopilot.pid import clip
from autopilot.reference import Reference
from autopilot.types import (
    AirframeState,
    AutopilotGains,
    AutopilotLimits,
    SurfaceCommands,
    Targets,
    TrimPoint,
)


@dataclass(slots=True)
class AutopilotDiagnostics:
    """What the autopilot aimed at in its last update (for tracking analyses).

    Attributes
    ----------
    speed_ref_mps, gamma_ref_rad, course_ref_rad : float
        Integrated references (before position corrections).
    bank_cmd_rad : float
        Bank command after limits.
    cross_track_m, height_error_m : float
        Position-loop errors (0 without position feedback).
    envelope_saturated : bool
        An envelope limit shaped the targets: speed range, acceleration, flight-path
        rate or range, turn rate, bank limit, or a leash of the references.
    control_saturated : bool
        A control limit was active: roll-rate limiter, pitch command range or an
        actuator (surface, throttle) at its stop.
    """

    speed_ref_mps: float
    gamma_ref_rad: float
    course_ref_rad: float
    bank_cmd_rad: float
    cross_track_m: float
    height_error_m: float
    envelope_saturated: bool
    control_saturated: bool

    @property
    def saturated(self) -> bool:
        """Any limit at all."""
        return self.envelope_saturated or self.control_saturated


class Autopilot:
    """Tracks speed, flight-path-rate and course-rate targets on one aircraft.

    Parameters
    ----------
    gains : AutopilotGains
    limits : AutopilotLimits
    trim : TrimPoint
        The trimmed start; surface commands are the trim plus increments.
    """

    def __init__(self, gains: AutopilotGains, limits: AutopilotLimits, trim: TrimPoint) -> None:
        self.gains = gains
        self.limits = limits
        self.trim = trim
        self.reference = Reference(limits, track_position=gains.position_feedback)
        self.lateral = LateralController(gains, limits, trim.aileron, trim.rudder)
        self.longitudinal = LongitudinalController(gains, limits, trim)
        self.diagnostics = AutopilotDiagnostics(
            trim.speed_mps, trim.gamma_rad, 0.0, 0.0, 0.0, 0.0, False, False
        )

    def reset(self, airframe: AirframeState) -> None:
        """Start all references at the measured state and clear every integrator."""
        self.reference.reset(airframe)
        self.lateral.reset(airframe.bank_rad)
        self.longitudinal.reset()
        ref = self.reference.state
        self.diagnostics = AutopilotDiagnostics(
            ref.speed_mps, ref.gamma_rad, ref.course_rad, airframe.bank_rad, 0.0, 0.0, False, False
        )

    def update(self, targets: Targets, airframe: AirframeState, dt_s: float) -> SurfaceCommands:
        """One autopilot step of ``dt_s`` seconds.

        Parameters
        ----------
        targets : Targets
            Speed [m/s], flight-path rate and course rate [rad/s].
        airframe : AirframeState
            The measured state.
        dt_s : float
            Autopilot period [s].

        Returns
        -------
        SurfaceCommands
            Normalised elevator, aileron, rudder and throttle.
        """
        g, lim = self.gains, self.limits
        ref = self.reference.update(targets, airframe, dt_s)
        course_corr = 0.0
        gamma_corr = 0.0
        cross, below = 0.0, 0.0
        if g.position_feedback:
            cross, below = self.reference.path_errors(airframe)
            v = max(airframe.airspeed_mps, 1.0)
            bound = lim.max_path_correction_rad
            course_corr = clip(-math.atan(cross / (v * g.cross_track_time_s)), -bound, bound)
            gamma_corr = clip(math.atan(below / (v * g.vertical_track_time_s)), -bound, bound)
        gamma_target = clip(ref.gamma_rad + gamma_corr, -lim.max_descent_rad, lim.max_climb_rad)
        gamma_target, protected = self._speed_protection(gamma_target, airframe.airspeed_mps)
        bank_cmd = self.lateral.bank_target(
            ref.course_rad, ref.course_rate_radps, course_corr, airframe, dt_s, ref.gamma_rate_radps
        )
        aileron, rudder = self.lateral.surfaces(bank_cmd, airframe, dt_s)
        elevator = self.longitudinal.elevator(gamma_target, airframe, dt_s)
        throttle = self.longitudinal.throttle(ref.speed_mps, gamma_target, airframe, dt_s)
        self.diagnostics = AutopilotDiagnostics(
            speed_ref_mps=ref.speed_mps,
            gamma_ref_rad=ref.gamma_rad,
            course_ref_rad=ref.course_rad,
            bank_cmd_rad=bank_cmd,
            cross_track_m=cross,
            height_error_m=below,
            envelope_saturated=ref.saturated or self.lateral.envelope_limited or protected,
            control_saturated=self.lateral.saturated or self.longitudinal.saturated,
        )
        return SurfaceCommands(elevator, aileron, rudder, throttle)

    def _speed_protection(self, gamma_rad: float, airspeed_mps: float) -> tuple[float, bool]:
        """Trade flight path for airspeed outside the speed range.

        Below ``min_speed`` the allowed climb falls linearly from ``max_climb`` to
        ``-max_descent`` at ``(1 - band) min_speed``; above ``max_speed`` the allowed
        descent falls to a climb at ``(1 + band) max_speed`` (``band`` =
        ``speed_protection_fraction``). This is what keeps an aircraft whose
        throttle is already at its stop (climbing near its ceiling) from
        decelerating into a stall while holding the commanded flight path.

        Returns
        -------
        (gamma_rad, active) : the protected flight-path target and whether it changed.
        """
        lim = self.limits
        band = lim.speed_protection_fraction
        span = lim.max_climb_rad + lim.max_descent_rad
        low = lim.min_speed_mps
        if airspeed_mps < low:
            allowed = lim.max_climb_rad - span * (low - airspeed_mps) / (band * low)
            if gamma_rad > allowed:
                return max(allowed, -lim.max_descent_rad), True
        high = lim.max_speed_mps
        if airspeed_mps > high:
            allowed = -lim.max_descent_rad + span * (airspeed_mps - high) / (band * high)
            if gamma_rad < allowed:
                return min(allowed, lim.max_climb_rad), True
        return gamma_rad, False
