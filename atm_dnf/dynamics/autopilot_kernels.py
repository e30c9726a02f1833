"""The autopilot's control laws for a whole fleet, in one compiled call per update.

The same laws as the readable :mod:`autopilot` package (its
:class:`~autopilot.reference.Reference` with position feedback,
:class:`~autopilot.lateral.LateralController`,
:class:`~autopilot.longitudinal.LongitudinalController`, :class:`~autopilot.pid.PID`,
:class:`~autopilot.pid.RateLimiter`, the speed protection and the diagnostics of
:class:`autopilot.Autopilot`), written as numba ``@njit(cache=True)`` loops over the
aircraft, operation for operation in the same order, so that the commands, the
diagnostics and the controller state equal the package's (tested within 1e-12 on
random states; in practice bit for bit, ``tests/test_autopilot_kernels.py``).
The package stays the oracle and the documentation of the laws; this module is the
fast path of the ``"python"`` autopilot backend. ``NUMBA_DISABLE_JIT=1`` runs the
same code as plain Python.

Everything travels as float64 tables, one row per aircraft:

* ``params`` (N, :data:`N_PARAMS`): gains, limits and trim (``P_*`` indices, in the
  field order of :class:`~autopilot.AutopilotGains`, :class:`~autopilot.AutopilotLimits`
  and :class:`~autopilot.TrimPoint`; :func:`pack_parameters`);
* ``state`` (N, :data:`N_STATE`): references, bank-command rate limiter, the four
  integrators (``S_*``);
* ``airframes`` (N, 13): :class:`~autopilot.AirframeState`'s fields in their order
  (``A_*``);
* ``targets`` (N, 3): speed [m/s], flight-path rate, course rate [rad/s];
* ``commands`` (N, 4): elevator, aileron, rudder, throttle (``C_*``), output;
* ``diagnostics`` (N, :data:`N_DIAGNOSTICS`): :class:`~autopilot.AutopilotDiagnostics`'
  fields in their order, the two flags as 0.0 / 1.0 (``D_*``), output.

The indices are literals (a cached kernel keeps the constants it was compiled
with); the import checks them against the dataclasses' fields.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import astuple, fields

import numpy as np
from numba import njit

from atm_dnf.state import FloatArray
from autopilot import AirframeState, AutopilotDiagnostics, AutopilotGains, AutopilotLimits
from autopilot import TrimPoint as _TrimPoint

# --- params: AutopilotGains ---
P_SPEED_KP = 0
P_SPEED_KI = 1
P_THROTTLE_PER_SIN_GAMMA = 2
P_THROTTLE_PER_LOAD_FACTOR = 3
P_COURSE_GAIN = 4
P_BANK_KP = 5
P_BANK_KI = 6
P_BANK_KD = 7
P_GAMMA_KP = 8
P_GAMMA_KI = 9
P_PITCH_KP = 10
P_PITCH_KI = 11
P_PITCH_KD = 12
P_PITCH_PER_LOAD_FACTOR = 13
P_BETA_K = 14
P_YAW_DAMPER_K = 15
P_POSITION_FEEDBACK = 16  # 1.0: on
P_CROSS_TRACK_TIME = 17
P_VERTICAL_TRACK_TIME = 18
# --- params: AutopilotLimits ---
P_MIN_SPEED = 19
P_MAX_SPEED = 20
P_MAX_ACCEL = 21
P_MAX_BANK = 22
P_MAX_ROLL_RATE = 23
P_MAX_TURN_RATE = 24
P_MAX_CLIMB = 25
P_MAX_DESCENT = 26
P_MAX_ELEVATION_RATE = 27
P_MAX_PITCH = 28
P_MIN_PITCH = 29
P_MAX_COURSE_ERROR = 30
P_MAX_GAMMA_ERROR = 31
P_MAX_PATH_CORRECTION = 32
P_GAMMA_SOFT_LIMIT = 33
P_SPEED_PROTECTION = 34
# --- params: TrimPoint ---
P_TRIM_SPEED = 35
P_TRIM_GAMMA = 36
P_TRIM_ALPHA = 37
P_TRIM_THROTTLE = 38
P_TRIM_ELEVATOR = 39
P_TRIM_AILERON = 40
P_TRIM_RUDDER = 41
N_PARAMS = 42

# --- state ---
S_SPEED_REF = 0  # ReferenceState.speed_mps
S_GAMMA_REF = 1
S_COURSE_REF = 2
S_GAMMA_RATE = 3  # the clipped rates integrated in the last update
S_COURSE_RATE = 4
S_NORTH = 5  # reference point [m] (position feedback only)
S_EAST = 6
S_DOWN = 7
S_BANK_CMD = 8  # the bank command's rate limiter output [rad]
S_BANK_INTEGRAL = 9  # PID integrators [output units]: bank -> aileron
S_GAMMA_INTEGRAL = 10  # flight path -> pitch command
S_PITCH_INTEGRAL = 11  # pitch -> elevator
S_SPEED_INTEGRAL = 12  # airspeed -> throttle
N_STATE = 13

# --- airframes (AirframeState's field order) ---
A_NORTH = 0
A_EAST = 1
A_DOWN = 2
A_AIRSPEED = 3
A_GAMMA = 4
A_COURSE = 5
A_BANK = 6
A_PITCH = 7
A_P = 8
A_Q = 9
A_R = 10
A_ALPHA = 11
A_BETA = 12
N_AIRFRAME = 13

# --- commands ---
C_ELEVATOR = 0
C_AILERON = 1
C_RUDDER = 2
C_THROTTLE = 3
N_COMMANDS = 4

# --- diagnostics (AutopilotDiagnostics' field order) ---
D_SPEED_REF = 0
D_GAMMA_REF = 1
D_COURSE_REF = 2
D_BANK_CMD = 3
D_CROSS_TRACK = 4
D_HEIGHT_ERROR = 5
D_ENVELOPE_SATURATED = 6  # 1.0: set
D_CONTROL_SATURATED = 7
N_DIAGNOSTICS = 8

G_MPS2 = 9.80665  # [m/s^2], as autopilot.lateral and autopilot.longitudinal
BANK_INTEGRATION_BAND_RAD = math.radians(3.0)  # as autopilot.lateral
BANK_INTEGRAL_LIMIT = 0.3  # the PIDs' integral limits [output units], as the controllers
GAMMA_INTEGRAL_SPAN_FRACTION = 0.25  # of the pitch command range
PITCH_INTEGRAL_LIMIT = 0.5
SPEED_INTEGRAL_LIMIT = 1.0
_TWO_PI = 2.0 * math.pi
_INF = math.inf

_PARAMETER_FIELDS = (
    "speed_kp speed_ki throttle_per_sin_gamma throttle_per_load_factor course_gain_ps bank_kp "
    "bank_ki bank_kd gamma_kp gamma_ki pitch_kp pitch_ki pitch_kd pitch_per_load_factor_rad "
    "beta_k yaw_damper_k position_feedback cross_track_time_s vertical_track_time_s "
    "min_speed_mps max_speed_mps max_accel_mps2 max_bank_rad max_roll_rate_radps "
    "max_turn_rate_radps max_climb_rad max_descent_rad max_elevation_rate_radps max_pitch_rad "
    "min_pitch_rad max_course_error_rad max_gamma_error_rad max_path_correction_rad "
    "gamma_soft_limit_s speed_protection_fraction "
    "speed_mps gamma_rad alpha_rad throttle elevator aileron rudder"
).split()
_AIRFRAME_FIELDS = (
    "north_m east_m down_m airspeed_mps gamma_rad course_rad bank_rad pitch_rad "
    "p_radps q_radps r_radps alpha_rad beta_rad"
).split()
_DIAGNOSTIC_FIELDS = (
    "speed_ref_mps gamma_ref_rad course_ref_rad bank_cmd_rad cross_track_m height_error_m "
    "envelope_saturated control_saturated"
).split()


def _names(*types: type) -> list[str]:
    return [f.name for t in types for f in fields(t)]


if (
    _names(AutopilotGains, AutopilotLimits, _TrimPoint) != _PARAMETER_FIELDS
    or len(_PARAMETER_FIELDS) != N_PARAMS
    or _names(AirframeState) != _AIRFRAME_FIELDS
    or _names(AutopilotDiagnostics) != _DIAGNOSTIC_FIELDS
):  # the literal indices above must follow the dataclasses
    raise RuntimeError("autopilot_kernels: the P_/A_/D_ indices no longer match autopilot.types")


def pack_parameters(gains: AutopilotGains, limits: AutopilotLimits, trim: _TrimPoint) -> FloatArray:
    """One aircraft's ``params`` row, shape (:data:`N_PARAMS`,)."""
    return np.array([*astuple(gains), *astuple(limits), *astuple(trim)], dtype=float)


def airframe_row(airframe: AirframeState) -> list[float]:
    """An :class:`~autopilot.AirframeState` as an ``airframes`` row (its fields in order)."""
    return [getattr(airframe, name) for name in _AIRFRAME_FIELDS]


# --- scalar building blocks (autopilot.pid), inlined by numba into the kernels ---


@njit(cache=True)
def _clip(value: float, low: float, high: float) -> float:
    """autopilot.pid.clip (NaN passes through)."""
    return low if value < low else high if value > high else value


@njit(cache=True)
def _max(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``b`` only if it is greater (NaN ``a`` stays)."""
    return b if b > a else a


@njit(cache=True)
def _min(a: float, b: float) -> float:
    """Python's ``min(a, b)``."""
    return b if b < a else a


@njit(cache=True)
def _wrap_pi(angle: float) -> float:
    """autopilot.pid.wrap_pi: to (-pi, pi]."""
    a = np.fmod(angle + math.pi, _TWO_PI)  # exact, as math.fmod
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi


@njit(cache=True)
def _pid(
    error: float,
    dt_s: float,
    rate: float,
    feedforward: float,
    kp: float,
    ki: float,
    kd: float,
    out_min: float,
    out_max: float,
    integral_limit: float,
    integration_band: float,
    integral: float,
) -> tuple[float, float, bool]:
    """autopilot.pid.PID.update; returns (output, new integral, saturated)."""
    unclipped = feedforward + kp * error + integral - kd * rate
    candidate = integral + ki * error * dt_s
    pushing_up = unclipped >= out_max and error > 0.0
    pushing_down = unclipped <= out_min and error < 0.0
    if not (pushing_up or pushing_down) and abs(error) < integration_band:
        integral = _clip(candidate, -integral_limit, integral_limit)
    raw = feedforward + kp * error + integral - kd * rate
    out = _clip(raw, out_min, out_max)
    return out, integral, out != raw


@njit(cache=True)
def fleet_reset(
    params: FloatArray, airframes: FloatArray, state: FloatArray, diagnostics: FloatArray
) -> None:
    """:meth:`autopilot.Autopilot.reset` of every aircraft.

    Parameters
    ----------
    params : ndarray, shape (N, N_PARAMS)
    airframes : ndarray, shape (N, 13)
        The measured states (AirframeState's fields).
    state : ndarray, shape (N, N_STATE)
        Output: references at the measured state, integrators cleared.
    diagnostics : ndarray, shape (N, N_DIAGNOSTICS)
        Output.
    """
    for i in range(params.shape[0]):
        pr, af, st = params[i], airframes[i], state[i]
        st[S_SPEED_REF] = _clip(af[A_AIRSPEED], pr[P_MIN_SPEED], pr[P_MAX_SPEED])
        st[S_GAMMA_REF] = _clip(af[A_GAMMA], -pr[P_MAX_DESCENT], pr[P_MAX_CLIMB])
        st[S_COURSE_REF] = af[A_COURSE]
        st[S_GAMMA_RATE] = 0.0
        st[S_COURSE_RATE] = 0.0
        st[S_NORTH] = af[A_NORTH]
        st[S_EAST] = af[A_EAST]
        st[S_DOWN] = af[A_DOWN]
        st[S_BANK_CMD] = _clip(af[A_BANK], -pr[P_MAX_BANK], pr[P_MAX_BANK])
        st[S_BANK_INTEGRAL] = _clip(0.0, -BANK_INTEGRAL_LIMIT, BANK_INTEGRAL_LIMIT)
        st[S_GAMMA_INTEGRAL] = 0.0
        st[S_PITCH_INTEGRAL] = 0.0
        st[S_SPEED_INTEGRAL] = 0.0
        dg = diagnostics[i]
        dg[D_SPEED_REF] = st[S_SPEED_REF]
        dg[D_GAMMA_REF] = st[S_GAMMA_REF]
        dg[D_COURSE_REF] = st[S_COURSE_REF]
        dg[D_BANK_CMD] = af[A_BANK]
        dg[D_CROSS_TRACK] = 0.0
        dg[D_HEIGHT_ERROR] = 0.0
        dg[D_ENVELOPE_SATURATED] = 0.0
        dg[D_CONTROL_SATURATED] = 0.0


@njit(cache=True)
def _reference(pr: FloatArray, st: FloatArray, tg: FloatArray, af: FloatArray, dt_s: float) -> bool:
    """autopilot.reference.Reference.update on one row of ``state``; returns saturated."""
    saturated = False
    speed_ref, gamma_ref, course_ref = st[S_SPEED_REF], st[S_GAMMA_REF], st[S_COURSE_REF]
    # speed: envelope, then the acceleration limit
    v_target = _clip(tg[0], pr[P_MIN_SPEED], pr[P_MAX_SPEED])
    saturated |= v_target != tg[0]
    dv_max = pr[P_MAX_ACCEL] * dt_s
    dv = _clip(v_target - speed_ref, -dv_max, dv_max)
    saturated |= abs(v_target - speed_ref) > dv_max
    speed = speed_ref + dv
    # flight path: soft rate limit near the angle limits, angle limits, leash
    max_rate = pr[P_MAX_ELEVATION_RATE]
    tau = pr[P_GAMMA_SOFT_LIMIT]
    up = _clip((pr[P_MAX_CLIMB] - gamma_ref) / tau, 0.1 * max_rate, max_rate)
    down = _clip((pr[P_MAX_DESCENT] + gamma_ref) / tau, 0.1 * max_rate, max_rate)
    g_rate = _clip(tg[1], -down, up)
    gamma = _clip(gamma_ref + g_rate * dt_s, -pr[P_MAX_DESCENT], pr[P_MAX_CLIMB])
    saturated |= g_rate != tg[1]
    g_rate_eff = (gamma - gamma_ref) / dt_s
    g_err = gamma - af[A_GAMMA]
    if abs(g_err) > pr[P_MAX_GAMMA_ERROR]:
        gamma = af[A_GAMMA] + math.copysign(pr[P_MAX_GAMMA_ERROR], g_err)
        saturated = True
    # course: rate limit and leash
    c_rate = _clip(tg[2], -pr[P_MAX_TURN_RATE], pr[P_MAX_TURN_RATE])
    saturated |= c_rate != tg[2]
    course = _wrap_pi(course_ref + c_rate * dt_s)
    c_err = _wrap_pi(course - af[A_COURSE])
    if abs(c_err) > pr[P_MAX_COURSE_ERROR]:
        course = _wrap_pi(af[A_COURSE] + math.copysign(pr[P_MAX_COURSE_ERROR], c_err))
        saturated = True
    # reference point: along the old reference velocity, then abeam the aircraft
    north, east, down_m = st[S_NORTH], st[S_EAST], st[S_DOWN]
    if pr[P_POSITION_FEEDBACK] != 0.0:
        cg, sg = math.cos(gamma_ref), math.sin(gamma_ref)
        cc, sc = math.cos(course_ref), math.sin(course_ref)
        north += speed_ref * cg * cc * dt_s
        east += speed_ref * cg * sc * dt_s
        down_m -= speed_ref * sg * dt_s
        along = (af[A_NORTH] - north) * cc + (af[A_EAST] - east) * sc
        north += along * cc
        east += along * sc
        down_m -= along * math.tan(gamma_ref)
    st[S_SPEED_REF] = speed
    st[S_GAMMA_REF] = gamma
    st[S_COURSE_REF] = course
    st[S_GAMMA_RATE] = g_rate_eff
    st[S_COURSE_RATE] = c_rate
    st[S_NORTH] = north
    st[S_EAST] = east
    st[S_DOWN] = down_m
    return saturated


@njit(cache=True)
def _speed_protection(pr: FloatArray, gamma: float, airspeed: float) -> tuple[float, bool]:
    """autopilot.Autopilot._speed_protection: (protected flight path, active)."""
    band = pr[P_SPEED_PROTECTION]
    span = pr[P_MAX_CLIMB] + pr[P_MAX_DESCENT]
    low = pr[P_MIN_SPEED]
    if airspeed < low:
        allowed = pr[P_MAX_CLIMB] - span * (low - airspeed) / (band * low)
        if gamma > allowed:
            return _max(allowed, -pr[P_MAX_DESCENT]), True
    high = pr[P_MAX_SPEED]
    if airspeed > high:
        allowed = -pr[P_MAX_DESCENT] + span * (airspeed - high) / (band * high)
        if gamma < allowed:
            return _min(allowed, pr[P_MAX_CLIMB]), True
    return gamma, False


@njit(cache=True)
def fleet_update(
    params: FloatArray,
    state: FloatArray,
    targets: FloatArray,
    airframes: FloatArray,
    dt_s: float,
    commands: FloatArray,
    diagnostics: FloatArray,
) -> None:
    """:meth:`autopilot.Autopilot.update` of every aircraft: one step of ``dt_s`` [s].

    Parameters
    ----------
    params : ndarray, shape (N, N_PARAMS)
    state : ndarray, shape (N, N_STATE)
        Controller state, updated in place.
    targets : ndarray, shape (N, 3)
        Speed [m/s], flight-path rate, course rate [rad/s].
    airframes : ndarray, shape (N, 13)
        The measured states (AirframeState's fields).
    dt_s : float
        Autopilot period [s].
    commands : ndarray, shape (N, 4)
        Output: normalised elevator, aileron, rudder, throttle.
    diagnostics : ndarray, shape (N, N_DIAGNOSTICS)
        Output.
    """
    for i in range(params.shape[0]):
        pr, st, tg, af = params[i], state[i], targets[i], airframes[i]
        ref_saturated = _reference(pr, st, tg, af, dt_s)
        airspeed = af[A_AIRSPEED]
        # position loop: cross-track and height errors -> course and flight-path corrections
        course_corr = 0.0
        gamma_corr = 0.0
        cross, below = 0.0, 0.0
        if pr[P_POSITION_FEEDBACK] != 0.0:
            dn = af[A_NORTH] - st[S_NORTH]
            de = af[A_EAST] - st[S_EAST]
            cross = -dn * math.sin(st[S_COURSE_REF]) + de * math.cos(st[S_COURSE_REF])
            below = af[A_DOWN] - st[S_DOWN]
            v = _max(airspeed, 1.0)
            bound = pr[P_MAX_PATH_CORRECTION]
            course_corr = _clip(-math.atan(cross / (v * pr[P_CROSS_TRACK_TIME])), -bound, bound)
            gamma_corr = _clip(math.atan(below / (v * pr[P_VERTICAL_TRACK_TIME])), -bound, bound)
        gamma_target = _clip(st[S_GAMMA_REF] + gamma_corr, -pr[P_MAX_DESCENT], pr[P_MAX_CLIMB])
        gamma_target, protected = _speed_protection(pr, gamma_target, airspeed)
        # lateral: course -> coordinated-turn bank command (rate limited) -> aileron; rudder
        err = _wrap_pi(st[S_COURSE_REF] + course_corr - af[A_COURSE])
        wanted = st[S_COURSE_RATE] + pr[P_COURSE_GAIN] * err
        chi_dot = _clip(wanted, -pr[P_MAX_TURN_RATE], pr[P_MAX_TURN_RATE])
        v = _max(airspeed, 1.0)
        cg = math.cos(af[A_GAMMA])
        raw = math.atan2(v * chi_dot * cg / G_MPS2, _max(v * st[S_GAMMA_RATE] / G_MPS2 + cg, 0.2))
        phi_c = _clip(raw, -pr[P_MAX_BANK], pr[P_MAX_BANK])
        step = pr[P_MAX_ROLL_RATE] * dt_s
        delta = phi_c - st[S_BANK_CMD]
        lateral_saturated = abs(delta) > step
        st[S_BANK_CMD] += _clip(delta, -step, step)
        bank_cmd = st[S_BANK_CMD]
        envelope_limited = chi_dot != wanted or phi_c != raw
        ail_trim = pr[P_TRIM_AILERON]
        ail_inc, st[S_BANK_INTEGRAL], bank_saturated = _pid(
            bank_cmd - af[A_BANK],
            dt_s,
            af[A_P],
            0.0,
            pr[P_BANK_KP],
            pr[P_BANK_KI],
            pr[P_BANK_KD],
            -1.0 - ail_trim,
            1.0 - ail_trim,
            BANK_INTEGRAL_LIMIT,
            BANK_INTEGRATION_BAND_RAD,
            st[S_BANK_INTEGRAL],
        )
        aileron = ail_trim + ail_inc
        r_turn = G_MPS2 * math.sin(af[A_BANK]) * math.cos(af[A_PITCH]) / v
        rudder = (
            pr[P_TRIM_RUDDER] - pr[P_BETA_K] * af[A_BETA] + pr[P_YAW_DAMPER_K] * (af[A_R] - r_turn)
        )
        rudder = _clip(rudder, -1.0, 1.0)
        lateral_saturated |= bank_saturated
        # longitudinal: flight path -> pitch command -> elevator
        min_pitch, max_pitch = pr[P_MIN_PITCH], pr[P_MAX_PITCH]
        cphi = _max(math.cos(af[A_BANK]), 0.2)
        speed_ratio = pr[P_TRIM_SPEED] / v
        lift_ratio = math.cos(af[A_GAMMA]) / cphi * (speed_ratio * speed_ratio)
        ff = gamma_target + pr[P_TRIM_ALPHA] + pr[P_PITCH_PER_LOAD_FACTOR] * (lift_ratio - 1.0)
        theta_c, st[S_GAMMA_INTEGRAL], gamma_saturated = _pid(
            gamma_target - af[A_GAMMA],
            dt_s,
            0.0,
            ff,
            pr[P_GAMMA_KP],
            pr[P_GAMMA_KI],
            0.0,
            min_pitch,
            max_pitch,
            GAMMA_INTEGRAL_SPAN_FRACTION * (max_pitch - min_pitch),
            _INF,
            st[S_GAMMA_INTEGRAL],
        )
        theta_c = _clip(theta_c, min_pitch, max_pitch)
        sphi = math.sin(af[A_BANK])
        q_turn = G_MPS2 * sphi * sphi / (v * cphi)
        elevator_trim = pr[P_TRIM_ELEVATOR]
        nose_up, st[S_PITCH_INTEGRAL], pitch_saturated = _pid(
            theta_c - af[A_PITCH],
            dt_s,
            af[A_Q] - q_turn,
            0.0,
            pr[P_PITCH_KP],
            pr[P_PITCH_KI],
            pr[P_PITCH_KD],
            -1.0 + elevator_trim,
            1.0 + elevator_trim,
            PITCH_INTEGRAL_LIMIT,
            _INF,
            st[S_PITCH_INTEGRAL],
        )
        elevator = elevator_trim - nose_up
        # airspeed -> throttle
        throttle_trim = pr[P_TRIM_THROTTLE]
        tff = pr[P_THROTTLE_PER_SIN_GAMMA] * (
            math.sin(gamma_target) - math.sin(pr[P_TRIM_GAMMA])
        ) + pr[P_THROTTLE_PER_LOAD_FACTOR] * (1.0 / (cphi * cphi) - 1.0)
        inc, st[S_SPEED_INTEGRAL], speed_saturated = _pid(
            st[S_SPEED_REF] - airspeed,
            dt_s,
            0.0,
            tff,
            pr[P_SPEED_KP],
            pr[P_SPEED_KI],
            0.0,
            -throttle_trim,
            1.0 - throttle_trim,
            SPEED_INTEGRAL_LIMIT,
            _INF,
            st[S_SPEED_INTEGRAL],
        )
        longitudinal_saturated = gamma_saturated or pitch_saturated or speed_saturated
        cm = commands[i]
        cm[C_ELEVATOR] = elevator
        cm[C_AILERON] = aileron
        cm[C_RUDDER] = rudder
        cm[C_THROTTLE] = throttle_trim + inc
        dg = diagnostics[i]
        dg[D_SPEED_REF] = st[S_SPEED_REF]
        dg[D_GAMMA_REF] = st[S_GAMMA_REF]
        dg[D_COURSE_REF] = st[S_COURSE_REF]
        dg[D_BANK_CMD] = bank_cmd
        dg[D_CROSS_TRACK] = cross
        dg[D_HEIGHT_ERROR] = below
        envelope = ref_saturated or envelope_limited or protected
        dg[D_ENVELOPE_SATURATED] = 1.0 if envelope else 0.0
        control = lateral_saturated or longitudinal_saturated
        dg[D_CONTROL_SATURATED] = 1.0 if control else 0.0


class FleetAutopilot:
    """The autopilots of N aircraft as tables, flown by :func:`fleet_update`.

    Parameters
    ----------
    params : ndarray, shape (N, N_PARAMS)
        Rows of :func:`pack_parameters`.

    Attributes
    ----------
    state : ndarray, shape (N, N_STATE)
    commands : ndarray, shape (N, 4)
        The last update's elevator, aileron, rudder, throttle.
    diagnostics : ndarray, shape (N, N_DIAGNOSTICS)
        The last update's (or the reset's) diagnostics.
    """

    def __init__(self, params: FloatArray) -> None:
        n = params.shape[0]
        self.params = np.ascontiguousarray(params, dtype=float).reshape(n, N_PARAMS)
        self.state = np.zeros((n, N_STATE))
        self.commands = np.zeros((n, N_COMMANDS))
        self.diagnostics = np.zeros((n, N_DIAGNOSTICS))

    @classmethod
    def of(
        cls, setups: Sequence[tuple[AutopilotGains, AutopilotLimits, _TrimPoint]]
    ) -> FleetAutopilot:
        """From one (gains, limits, trim) per aircraft."""
        rows = [pack_parameters(*setup) for setup in setups]
        return cls(np.array(rows, dtype=float).reshape(len(rows), N_PARAMS))

    def reset(self, airframes: FloatArray) -> None:
        """References at the measured states (N, 13), integrators cleared."""
        fleet_reset(self.params, airframes, self.state, self.diagnostics)

    def update(self, targets: FloatArray, airframes: FloatArray, dt_s: float) -> FloatArray:
        """One step of every autopilot; returns :attr:`commands` (N, 4), overwritten."""
        fleet_update(
            self.params, self.state, targets, airframes, dt_s, self.commands, self.diagnostics
        )
        return self.commands
