"""Value types of the autopilot: gains, limits, trim point, airframe state, targets, outputs.

SI units and radians; angles follow the aircraft conventions (bank positive
right wing down, pitch and flight-path angle positive nose/velocity up,
course clockwise from north). Surface commands are JSBSim-normalised
(``[-1, 1]``; +elevator = nose down, +aileron = roll right, +rudder = nose
left) and throttle is ``[0, 1]``.

The per-tick records (:class:`AirframeState`, :class:`Targets`,
:class:`SurfaceCommands`) are slotted, non-frozen dataclasses because one of
each is built for every aircraft at every autopilot tick (a frozen 13-field
dataclass costs about five times as much to construct); treat them as values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of every loop (filled from an aircraft profile's ``[autopilot]`` table).

    Attributes
    ----------
    speed_kp : float
        Throttle per airspeed error [1/(m/s)].
    speed_ki : float
        Throttle per integrated airspeed error [1/m].
    throttle_per_sin_gamma : float
        Flight-path feed-forward: throttle increment per unit of
        ``sin(gamma_ref) - sin(gamma_trim)`` (about weight / maximum thrust).
    throttle_per_load_factor : float
        Turn feed-forward: throttle increment per ``(n^2 - 1)``, ``n = 1/cos(bank)``
        (induced drag grows with n^2).
    course_gain_ps : float
        Course error -> extra turn rate [1/s] (inverse heading-loop time constant).
    bank_kp, bank_ki, bank_kd : float
        Aileron per bank error [1/rad], per integrated error [1/(rad s)], per roll
        rate [s/rad].
    gamma_kp, gamma_ki : float
        Pitch command per flight-path error [rad/rad] and per integrated error [1/s].
    pitch_kp, pitch_ki, pitch_kd : float
        Elevator per pitch error [1/rad], per integrated error [1/(rad s)], per
        pitch rate [s/rad] (the sign to JSBSim's nose-down-positive elevator is
        applied inside).
    pitch_per_load_factor_rad : float
        Lift feed-forward of the pitch command [rad]: extra pitch per unit of
        ``n (V_trim / V)^2 - 1`` (the trim angle of attack above zero lift).
    beta_k : float
        Rudder per sideslip [1/rad].
    yaw_damper_k : float
        Rudder per yaw-rate excess over the coordinated-turn rate [s/rad].
    position_feedback : bool
        Track the integrated reference path laterally and vertically.
    cross_track_time_s : float
        Time constant of the cross-track loop [s] (3-4 times the heading loop's
        ``1 / course_gain_ps``).
    vertical_track_time_s : float
        Time constant of the vertical path loop [s].
    """

    speed_kp: float
    speed_ki: float
    throttle_per_sin_gamma: float
    throttle_per_load_factor: float
    course_gain_ps: float
    bank_kp: float
    bank_ki: float
    bank_kd: float
    gamma_kp: float
    gamma_ki: float
    pitch_kp: float
    pitch_ki: float
    pitch_kd: float
    pitch_per_load_factor_rad: float
    beta_k: float
    yaw_damper_k: float
    position_feedback: bool = False
    cross_track_time_s: float = 30.0
    vertical_track_time_s: float = 30.0


@dataclass(frozen=True)
class AutopilotLimits:
    """Envelope and actuator limits the autopilot respects.

    Attributes
    ----------
    min_speed_mps, max_speed_mps : float
        Airspeed reference range [m/s].
    max_accel_mps2 : float
        Rate limit of the airspeed reference [m/s^2].
    max_bank_rad : float
        Bank command limit.
    max_roll_rate_radps : float
        Rate limit of the bank command [rad/s].
    max_turn_rate_radps : float
        Limit of the commanded course rate [rad/s].
    max_climb_rad, max_descent_rad : float
        Flight-path reference range ``[-max_descent, max_climb]``.
    max_elevation_rate_radps : float
        Limit of the commanded flight-path rate [rad/s].
    max_pitch_rad, min_pitch_rad : float
        Pitch command range (``min_pitch_rad`` negative).
    max_course_error_rad : float
        Leash: the course reference is never more than this ahead of the
        actual course, so an infeasible turn cannot wrap past 180 deg and reverse.
    max_gamma_error_rad : float
        Leash of the flight-path reference.
    max_path_correction_rad : float
        Bound on the course / flight-path correction of the position loop.
    gamma_soft_limit_s : float
        Time constant of the flight-path reference's approach to its limits [s].
    speed_protection_fraction : float
        Width of the speed-protection bands below the minimum and above the
        maximum speed, as a fraction of that speed (see
        :meth:`Autopilot._speed_protection`).
    """

    min_speed_mps: float
    max_speed_mps: float
    max_accel_mps2: float
    max_bank_rad: float
    max_roll_rate_radps: float
    max_turn_rate_radps: float
    max_climb_rad: float
    max_descent_rad: float
    max_elevation_rate_radps: float
    max_pitch_rad: float = math.radians(20.0)
    min_pitch_rad: float = math.radians(-15.0)
    max_course_error_rad: float = math.radians(30.0)
    max_gamma_error_rad: float = math.radians(5.0)
    max_path_correction_rad: float = math.radians(20.0)
    gamma_soft_limit_s: float = 1.0
    speed_protection_fraction: float = 0.05


@dataclass(frozen=True)
class TrimPoint:
    """Controls and attitude of the trimmed start (increments are added to it).

    Attributes
    ----------
    speed_mps, gamma_rad, alpha_rad : float
        Trim airspeed [m/s], flight-path angle and angle of attack [rad].
    throttle, elevator, aileron, rudder : float
        Trimmed normalised commands. For JSBSim the elevator trim lives in
        ``fcs/pitch-trim-cmd-norm`` and is passed here as 0 (the autopilot only
        drives ``fcs/elevator-cmd-norm``).
    """

    speed_mps: float
    gamma_rad: float
    alpha_rad: float
    throttle: float
    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0


@dataclass(slots=True)
class AirframeState:
    """What the autopilot measures (one aircraft, one instant).

    Attributes
    ----------
    north_m, east_m, down_m : float
        Position in the local NED frame [m] (used by the position loop only).
    airspeed_mps : float
        True airspeed [m/s].
    gamma_rad, course_rad : float
        Flight-path angle and course of the velocity vector [rad].
    bank_rad, pitch_rad : float
        Euler bank (phi) and pitch (theta) [rad].
    p_radps, q_radps, r_radps : float
        Body roll, pitch and yaw rates [rad/s].
    alpha_rad, beta_rad : float
        Angle of attack and sideslip [rad].
    """

    north_m: float
    east_m: float
    down_m: float
    airspeed_mps: float
    gamma_rad: float
    course_rad: float
    bank_rad: float
    pitch_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    alpha_rad: float
    beta_rad: float


@dataclass(slots=True)
class Targets:
    """What the planner asks for: the paper's (u, omega2, omega3).

    Attributes
    ----------
    speed_mps : float
        Airspeed target [m/s].
    gamma_rate_radps : float
        Flight-path (elevation) rate [rad/s].
    course_rate_radps : float
        Course (azimuth) rate [rad/s].
    """

    speed_mps: float
    gamma_rate_radps: float
    course_rate_radps: float


@dataclass(slots=True)
class SurfaceCommands:
    """Normalised actuator commands (increments already added to the trim).

    Attributes
    ----------
    elevator, aileron, rudder : float
        In ``[-1, 1]``.
    throttle : float
        In ``[0, 1]``.
    """

    elevator: float
    aileron: float
    rudder: float
    throttle: float
