"""Longitudinal loops: flight-path angle -> pitch -> elevator; airspeed -> throttle.

    pitch command theta_c = gamma_t + alpha_trim + K_a (n (V_trim / V)^2 - 1) + PI(gamma_t - gamma)
    elevator      = trim - PID(theta_c - theta, rate = q - q_turn)   (+elevator = nose down)
    throttle      = trim + K_ff (sin gamma_t - sin gamma_trim) + K_nt (n^2 - 1) + PI(V_ref - V)

with the load factor of a coordinated turn ``n = cos(gamma) / cos(phi)`` and the
body pitch rate of a steady turn ``q_turn = g sin(phi)^2 / (V cos(phi))``. The
feed-forward ``K_a (n (V_trim / V)^2 - 1)`` is the extra angle of attack that lift
``~ (alpha - alpha_0) V^2 = n W`` needs away from the trim point, with ``K_a`` the
trim angle of attack above zero lift (``pitch_per_load_factor_rad``, measured).
``gamma_t`` is the flight-path reference plus the position loop's correction.
"""

from __future__ import annotations

import math

from autopilot.pid import PID, clip
from autopilot.types import AirframeState, AutopilotGains, AutopilotLimits, TrimPoint

G_MPS2 = 9.80665  # [m/s^2]


class LongitudinalController:
    """Pitch, elevator and throttle laws for one aircraft.

    Parameters
    ----------
    gains : AutopilotGains
    limits : AutopilotLimits
    trim : TrimPoint
    """

    def __init__(self, gains: AutopilotGains, limits: AutopilotLimits, trim: TrimPoint) -> None:
        self.gains = gains
        self.limits = limits
        self.trim = trim
        pitch_span = limits.max_pitch_rad - limits.min_pitch_rad
        self.gamma_pid = PID(
            gains.gamma_kp,
            gains.gamma_ki,
            0.0,
            limits.min_pitch_rad,
            limits.max_pitch_rad,
            integral_limit=0.25 * pitch_span,
        )
        # The PID output is a nose-up elevator increment; negated for JSBSim.
        self.pitch_pid = PID(
            gains.pitch_kp,
            gains.pitch_ki,
            gains.pitch_kd,
            -1.0 + trim.elevator,
            1.0 + trim.elevator,
            integral_limit=0.5,
        )
        self.speed_pid = PID(
            gains.speed_kp,
            gains.speed_ki,
            0.0,
            -trim.throttle,
            1.0 - trim.throttle,
            integral_limit=1.0,
        )
        self.saturated = False

    def reset(self) -> None:
        """Clear the integrators."""
        self.gamma_pid.reset()
        self.pitch_pid.reset()
        self.speed_pid.reset()
        self.saturated = False

    def elevator(self, gamma_target_rad: float, airframe: AirframeState, dt_s: float) -> float:
        """Normalised elevator command for the flight-path target."""
        g, lim, trim = self.gains, self.limits, self.trim
        cphi = max(math.cos(airframe.bank_rad), 0.2)
        v = max(airframe.airspeed_mps, 1.0)
        speed_ratio = trim.speed_mps / v
        # squared by one multiplication (x ** 2 is libm's pow, not always the rounded x * x)
        lift_ratio = math.cos(airframe.gamma_rad) / cphi * (speed_ratio * speed_ratio)
        ff = gamma_target_rad + trim.alpha_rad + g.pitch_per_load_factor_rad * (lift_ratio - 1.0)
        theta_c = self.gamma_pid.update(gamma_target_rad - airframe.gamma_rad, dt_s, feedforward=ff)
        theta_c = clip(theta_c, lim.min_pitch_rad, lim.max_pitch_rad)
        sphi = math.sin(airframe.bank_rad)
        q_turn = G_MPS2 * sphi * sphi / (v * cphi)
        nose_up = self.pitch_pid.update(
            theta_c - airframe.pitch_rad, dt_s, rate=airframe.q_radps - q_turn
        )
        self.saturated = self.gamma_pid.saturated or self.pitch_pid.saturated
        return trim.elevator - nose_up

    def throttle(
        self, speed_ref_mps: float, gamma_target_rad: float, airframe: AirframeState, dt_s: float
    ) -> float:
        """Throttle command in [0, 1] for the airspeed reference."""
        g, trim = self.gains, self.trim
        cphi = max(math.cos(airframe.bank_rad), 0.2)
        ff = g.throttle_per_sin_gamma * (
            math.sin(gamma_target_rad) - math.sin(trim.gamma_rad)
        ) + g.throttle_per_load_factor * (1.0 / (cphi * cphi) - 1.0)
        inc = self.speed_pid.update(speed_ref_mps - airframe.airspeed_mps, dt_s, feedforward=ff)
        self.saturated |= self.speed_pid.saturated
        return trim.throttle + inc
