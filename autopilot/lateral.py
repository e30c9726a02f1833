"""Lateral-directional loops: course -> coordinated-turn bank -> ailerons; rudder.

Sideslip and yaw-rate feedback drive the rudder (turn coordination and yaw damping).

    course rate  chi_dot = chi_dot_ref + K_chi * wrap(chi_ref + chi_path - chi)
    bank command phi_c   = atan2(V chi_dot cos(gamma) / g, V gamma_dot_ref / g + cos(gamma))
                           (coordinated turn; = atan(V chi_dot / g) in level flight), clipped,
                           rate limited
    aileron      = trim + PID(phi_c - phi, rate = p)
    rudder       = trim - K_beta * beta + K_r * (r - g sin(phi) cos(theta) / V)

``chi_path`` is the position loop's correction toward the reference track
(zero without position feedback). The general bank command follows from the
point-mass equations of coordinated flight, ``V chi_dot cos(gamma) = g n sin(phi)``
and ``V gamma_dot = g (n cos(phi) - cos(gamma))``: a banked pull-up turns faster
than a level turn at the same bank, so the bank is reduced while the flight path
is commanded up (and increased while it is commanded down).
"""

from __future__ import annotations

import math

from autopilot.pid import PID, RateLimiter, clip, wrap_pi
from autopilot.types import AirframeState, AutopilotGains, AutopilotLimits

G_MPS2 = 9.80665  # [m/s^2]
BANK_INTEGRATION_BAND_RAD = math.radians(3.0)  # the bank integrator trims out small errors only


class LateralController:
    """Bank, aileron and rudder laws for one aircraft.

    Parameters
    ----------
    gains : AutopilotGains
    limits : AutopilotLimits
    aileron_trim, rudder_trim : float
        Trimmed normalised commands.
    """

    def __init__(
        self,
        gains: AutopilotGains,
        limits: AutopilotLimits,
        aileron_trim: float = 0.0,
        rudder_trim: float = 0.0,
    ) -> None:
        self.gains = gains
        self.limits = limits
        self.aileron_trim = aileron_trim
        self.rudder_trim = rudder_trim
        self.bank_pid = PID(
            gains.bank_kp,
            gains.bank_ki,
            gains.bank_kd,
            -1.0 - aileron_trim,
            1.0 - aileron_trim,
            integral_limit=0.3,
            integration_band=BANK_INTEGRATION_BAND_RAD,
        )
        self.bank_command = RateLimiter(limits.max_roll_rate_radps)
        self.envelope_limited = False  # turn-rate or bank limit clipped the command
        self.saturated = False  # roll-rate limiter or aileron limit active

    def reset(self, bank_rad: float) -> None:
        """Start with the bank command at the measured bank and no integral."""
        self.bank_pid.reset()
        self.bank_command.value = clip(
            bank_rad, -self.limits.max_bank_rad, self.limits.max_bank_rad
        )
        self.envelope_limited = False
        self.saturated = False

    def bank_target(
        self,
        course_ref_rad: float,
        course_rate_ref_radps: float,
        path_correction_rad: float,
        airframe: AirframeState,
        dt_s: float,
        gamma_rate_ref_radps: float = 0.0,
    ) -> float:
        """Bank command [rad] for the reference course, course rate and flight-path rate."""
        g, lim = self.gains, self.limits
        err = wrap_pi(course_ref_rad + path_correction_rad - airframe.course_rad)
        wanted = course_rate_ref_radps + g.course_gain_ps * err
        # The feedback never asks for more than the envelope's turn rate: when the
        # reference itself turns at the limit, the lag stays (bounded by the leash).
        chi_dot = clip(wanted, -lim.max_turn_rate_radps, lim.max_turn_rate_radps)
        v = max(airframe.airspeed_mps, 1.0)
        cg = math.cos(airframe.gamma_rad)
        raw = math.atan2(
            v * chi_dot * cg / G_MPS2, max(v * gamma_rate_ref_radps / G_MPS2 + cg, 0.2)
        )
        phi_c = clip(raw, -lim.max_bank_rad, lim.max_bank_rad)
        out = self.bank_command.update(phi_c, dt_s)
        self.envelope_limited = chi_dot != wanted or phi_c != raw
        self.saturated = self.bank_command.limited
        return out

    def surfaces(
        self, bank_cmd_rad: float, airframe: AirframeState, dt_s: float
    ) -> tuple[float, float]:
        """(aileron, rudder) normalised commands."""
        g = self.gains
        ail_inc = self.bank_pid.update(
            bank_cmd_rad - airframe.bank_rad, dt_s, rate=airframe.p_radps
        )
        aileron = self.aileron_trim + ail_inc
        v = max(airframe.airspeed_mps, 1.0)
        r_turn = G_MPS2 * math.sin(airframe.bank_rad) * math.cos(airframe.pitch_rad) / v
        rudder = (
            self.rudder_trim
            - g.beta_k * airframe.beta_rad
            + g.yaw_damper_k * (airframe.r_radps - r_turn)
        )
        rudder = clip(rudder, -1.0, 1.0)
        self.saturated |= self.bank_pid.saturated
        return aileron, rudder
