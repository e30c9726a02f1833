"""Aircraft profiles (``aircraft/<name>.toml``): JSBSim model, envelope, failure limits, gains.

A profile is data about one airframe: which JSBSim model flies it, the flight
envelope the ``flyable`` policy clips commands to (measured with JSBSim by
:mod:`atm_dnf.dynamics.jsbsim_envelope`, the raw measurements kept in the
``[measured]`` table), the limits beyond which a 6-DOF run is declared failed,
the default capture radius and the autopilot gains. :func:`load_profile`
validates everything and reports every problem at once, one line each:
``aircraft/x.toml: envelope.max_bank_deg: expected a positive number, got -3``.

File layout (``schema_version = 1``; every dimensional key carries its unit)::

    schema_version = 1
    name = "c172p"
    description = "..."
    [jsbsim]      model, engine ("piston" | "jet"), retract_gear
    [envelope]    reference_alt_m, min/cruise/max_speed_mps, max_bank_deg,
                  max_roll_rate_degps, max_climb_deg, max_descent_deg,
                  max_turn_rate_degps, max_elevation_rate_degps, max_accel_mps2,
                  min_trim_alt_m, max_trim_alt_m
    [failure]     stall_alpha_deg, max_bank_deg, max_pitch_deg, min_pitch_deg,
                  min_agl_m, min_speed_fraction
    [capture]     radius_m
    [autopilot]   the fields of autopilot.AutopilotGains (angles in the
                  file are ``*_deg``-free gains: per radian, as named)
    [measured]    free-form numbers with units in their names (documentation)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from atm_dnf.errors import InputError, problem
from atm_dnf.paths import aircraft_dir
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import Envelope
from autopilot import AutopilotGains, AutopilotLimits

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

SCHEMA_VERSION = 1
G_MPS2 = 9.80665  # [m/s^2]


@dataclass(frozen=True)
class EnvelopeSpec:
    """Flight envelope of one airframe at its reference altitude (SI, radians).

    Speeds are true airspeeds [m/s] at ``reference_alt_m``.
    """

    reference_alt_m: float
    min_speed_mps: float
    cruise_speed_mps: float
    max_speed_mps: float
    max_bank_rad: float
    max_roll_rate_radps: float
    max_climb_rad: float
    max_descent_rad: float
    max_turn_rate_radps: float
    max_elevation_rate_radps: float
    max_accel_mps2: float
    min_trim_alt_m: float
    max_trim_alt_m: float

    @property
    def min_turn_radius_m(self) -> float:
        """Radius of the tightest turn the envelope guarantees at every speed [m].

        The turn-rate limit holds at every envelope speed, so at the maximum
        speed the turn radius is ``max_speed / max_turn_rate``; a capture region
        smaller than that can be circled forever without being entered.
        """
        return self.max_speed_mps / self.max_turn_rate_radps


@dataclass(frozen=True)
class FailureLimits:
    """Beyond these a 6-DOF run stops with a :class:`FlightModelFailure`.

    Attributes
    ----------
    stall_alpha_rad : float
        Angle of attack of the lift peak (``stall``).
    min_speed_fraction : float
        ``stall`` also when airspeed < this fraction of ``min_speed_mps``.
    max_bank_rad : float
        ``loss_of_control`` beyond this bank.
    max_pitch_rad, min_pitch_rad : float
        ``loss_of_control`` outside this pitch range.
    min_agl_m : float
        ``ground_contact`` below this height above ground [m].
    """

    stall_alpha_rad: float
    min_speed_fraction: float
    max_bank_rad: float
    max_pitch_rad: float
    min_pitch_rad: float
    min_agl_m: float


@dataclass(frozen=True)
class AircraftProfile:
    """A validated aircraft profile.

    Attributes
    ----------
    name, description : str
    source : Path
        The file it was read from.
    jsbsim_model : str
        JSBSim aircraft name.
    piston : bool
        Piston engine(s): mixture and propeller advance are set at start-up.
    retract_gear : bool
        Retract the landing gear before the trim.
    envelope : EnvelopeSpec
    failure : FailureLimits
    capture_radius_m : float
        Default capture radius of the flyable policy [m] (>= the turn radius at
        the maximum speed, :attr:`EnvelopeSpec.min_turn_radius_m`).
    gains : AutopilotGains
    measured : dict of str to float
        The JSBSim measurements the envelope was chosen from.
    """

    name: str
    description: str
    source: Path
    jsbsim_model: str
    piston: bool
    retract_gear: bool
    envelope: EnvelopeSpec
    failure: FailureLimits
    capture_radius_m: float
    gains: AutopilotGains
    measured: Mapping[str, float] = field(default_factory=dict)

    def autopilot_limits(self) -> AutopilotLimits:
        """The envelope as the autopilot's limits (pitch range inside the failure range)."""
        env, fail = self.envelope, self.failure
        return AutopilotLimits(
            min_speed_mps=env.min_speed_mps,
            max_speed_mps=env.max_speed_mps,
            max_accel_mps2=env.max_accel_mps2,
            max_bank_rad=env.max_bank_rad,
            max_roll_rate_radps=env.max_roll_rate_radps,
            max_turn_rate_radps=env.max_turn_rate_radps,
            max_climb_rad=env.max_climb_rad,
            max_descent_rad=env.max_descent_rad,
            max_elevation_rate_radps=env.max_elevation_rate_radps,
            max_pitch_rad=0.6 * fail.max_pitch_rad,
            min_pitch_rad=0.6 * fail.min_pitch_rad,
        )


# --- schema -------------------------------------------------------------------------------

_POSITIVE = "a positive number"
_FRACTION = "a number in (0, 1]"

#: TOML key -> (field name, conversion factor to SI, rule)
_ENVELOPE_KEYS: dict[str, tuple[str, float, str]] = {
    "reference_alt_m": ("reference_alt_m", 1.0, "number"),
    "min_speed_mps": ("min_speed_mps", 1.0, "positive"),
    "cruise_speed_mps": ("cruise_speed_mps", 1.0, "positive"),
    "max_speed_mps": ("max_speed_mps", 1.0, "positive"),
    "max_bank_deg": ("max_bank_rad", math.pi / 180.0, "positive"),
    "max_roll_rate_degps": ("max_roll_rate_radps", math.pi / 180.0, "positive"),
    "max_climb_deg": ("max_climb_rad", math.pi / 180.0, "positive"),
    "max_descent_deg": ("max_descent_rad", math.pi / 180.0, "positive"),
    "max_turn_rate_degps": ("max_turn_rate_radps", math.pi / 180.0, "positive"),
    "max_elevation_rate_degps": ("max_elevation_rate_radps", math.pi / 180.0, "positive"),
    "max_accel_mps2": ("max_accel_mps2", 1.0, "positive"),
    "min_trim_alt_m": ("min_trim_alt_m", 1.0, "number"),
    "max_trim_alt_m": ("max_trim_alt_m", 1.0, "number"),
}

_FAILURE_KEYS: dict[str, tuple[str, float, str]] = {
    "stall_alpha_deg": ("stall_alpha_rad", math.pi / 180.0, "positive"),
    "min_speed_fraction": ("min_speed_fraction", 1.0, "fraction"),
    "max_bank_deg": ("max_bank_rad", math.pi / 180.0, "positive"),
    "max_pitch_deg": ("max_pitch_rad", math.pi / 180.0, "positive"),
    "min_pitch_deg": ("min_pitch_rad", math.pi / 180.0, "negative"),
    "min_agl_m": ("min_agl_m", 1.0, "nonnegative"),
}

_GAIN_FIELDS = {f.name: f for f in dataclasses.fields(AutopilotGains)}
_ENGINES = ("piston", "jet")
_TOP_KEYS = (
    "schema_version",
    "name",
    "description",
    "jsbsim",
    "envelope",
    "failure",
    "capture",
    "autopilot",
    "measured",
)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_number(value: object, rule: str) -> str | None:
    """The expectation that ``value`` fails, or None if it passes ``rule``."""
    expect = {
        "number": "a finite number",
        "positive": _POSITIVE,
        "negative": "a negative number",
        "nonnegative": "a number >= 0",
        "fraction": _FRACTION,
    }[rule]
    if not _is_number(value):
        return expect
    v = float(value)  # type: ignore[arg-type]
    ok = {
        "number": True,
        "positive": v > 0.0,
        "negative": v < 0.0,
        "nonnegative": v >= 0.0,
        "fraction": 0.0 < v <= 1.0,
    }[rule]
    return None if ok else expect


class _Collector:
    """Problems of one file, in reading order."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, key: str, expected: str, got: object | None = None) -> None:
        self.lines.append(problem(self.source, key, expected, got))

    def missing(self, key: str, expected: str) -> None:
        self.lines.append(f"{self.source}: {key}: expected {expected}, got nothing")


def _table(data: Mapping[str, Any], key: str, out: _Collector) -> Mapping[str, Any]:
    value = data.get(key)
    if value is None:
        out.missing(f"[{key}]", "a table")
        return {}
    if not isinstance(value, Mapping):
        out.add(key, "a table", value)
        return {}
    return value


def _numbers(
    table: Mapping[str, Any],
    prefix: str,
    keys: Mapping[str, tuple[str, float, str]],
    out: _Collector,
) -> dict[str, float]:
    """Convert the numeric keys of one table; report unknown and missing keys."""
    values: dict[str, float] = {}
    for key in table:
        if key not in keys:
            out.add(f"{prefix}.{key}", f"one of {', '.join(keys)} (unknown key)", key)
    for key, (name, factor, rule) in keys.items():
        if key not in table:
            out.missing(f"{prefix}.{key}", _POSITIVE if rule == "positive" else "a number")
            continue
        bad = _check_number(table[key], rule)
        if bad is not None:
            out.add(f"{prefix}.{key}", bad, table[key])
            continue
        values[name] = float(table[key]) * factor
    return values


def _gains(table: Mapping[str, Any], out: _Collector) -> AutopilotGains | None:
    values: dict[str, Any] = {}
    for key in table:
        if key not in _GAIN_FIELDS:
            out.add(f"autopilot.{key}", f"one of {', '.join(_GAIN_FIELDS)} (unknown key)", key)
    for name, fld in _GAIN_FIELDS.items():
        has_default = fld.default is not dataclasses.MISSING
        if name not in table:
            if not has_default:
                out.missing(f"autopilot.{name}", "a number >= 0")
            continue
        value = table[name]
        if fld.type in (bool, "bool"):
            if not isinstance(value, bool):
                out.add(f"autopilot.{name}", "true or false", value)
                continue
        else:
            bad = _check_number(value, "positive" if name.endswith("_time_s") else "nonnegative")
            if bad is not None:
                out.add(f"autopilot.{name}", bad, value)
                continue
            value = float(value)
        values[name] = value
    required = [n for n, f in _GAIN_FIELDS.items() if f.default is dataclasses.MISSING]
    if not all(n in values for n in required) or len(out.lines) > 0:
        return None
    return AutopilotGains(**values)


def _display_name(path: Path) -> str:
    """``aircraft/<file>`` for the shipped profiles, the path as given otherwise."""
    try:
        if path.resolve().parent == aircraft_dir().resolve():
            return f"aircraft/{path.name}"
    except OSError:
        pass
    return str(path)


def resolve_profile_path(name_or_path: str | Path) -> Path:
    """``aircraft/<name>.toml`` for a bare name, the path itself otherwise."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or "/" in text or text.endswith(".toml"):
        return Path(name_or_path)
    return aircraft_dir() / f"{text}.toml"


def parse_profile(data: Mapping[str, Any], source: Path) -> AircraftProfile:
    """Validate a parsed profile table (see :func:`load_profile`)."""
    out = _Collector(_display_name(source))
    for key in data:
        if key not in _TOP_KEYS:
            out.add(key, f"one of {', '.join(_TOP_KEYS)} (unknown key)", key)
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        out.add(
            "schema_version", f"{SCHEMA_VERSION}", version if version is not None else "nothing"
        )
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        out.add("name", "a non-empty string", name if name is not None else "nothing")
    description = data.get("description", "")
    if not isinstance(description, str):
        out.add("description", "a string", description)

    jsb = _table(data, "jsbsim", out)
    for key in jsb:
        if key not in ("model", "engine", "retract_gear"):
            out.add(f"jsbsim.{key}", "one of model, engine, retract_gear (unknown key)", key)
    model = jsb.get("model")
    if jsb and (not isinstance(model, str) or not model.strip()):
        out.add("jsbsim.model", "a JSBSim aircraft name", model if model is not None else "nothing")
    engine = jsb.get("engine")
    if jsb and engine not in _ENGINES:
        out.add(
            "jsbsim.engine",
            " or ".join(f'"{e}"' for e in _ENGINES),
            engine if engine is not None else "nothing",
        )
    retract = jsb.get("retract_gear", False)
    if not isinstance(retract, bool):
        out.add("jsbsim.retract_gear", "true or false", retract)

    env_values = _numbers(_table(data, "envelope", out), "envelope", _ENVELOPE_KEYS, out)
    fail_values = _numbers(_table(data, "failure", out), "failure", _FAILURE_KEYS, out)
    capture = _table(data, "capture", out)
    for key in capture:
        if key != "radius_m":
            out.add(f"capture.{key}", "radius_m (unknown key)", key)
    capture_radius = capture.get("radius_m")
    if capture and _check_number(capture_radius, "positive") is not None:
        out.add(
            "capture.radius_m",
            _POSITIVE,
            capture_radius if capture_radius is not None else "nothing",
        )
    gains = _gains(_table(data, "autopilot", out), out)
    measured_table = data.get("measured", {})
    measured: dict[str, float] = {}
    if not isinstance(measured_table, Mapping):
        out.add("measured", "a table", measured_table)
    else:
        for key, value in measured_table.items():
            if not _is_number(value):
                out.add(f"measured.{key}", "a finite number", value)
            else:
                measured[key] = float(value)

    envelope: EnvelopeSpec | None = None
    if len(env_values) == len(_ENVELOPE_KEYS):
        envelope = EnvelopeSpec(**env_values)
        _check_envelope(envelope, out)
    failure: FailureLimits | None = None
    if len(fail_values) == len(_FAILURE_KEYS):
        failure = FailureLimits(**fail_values)
        if envelope is not None and failure.max_bank_rad <= envelope.max_bank_rad:
            out.add(
                "failure.max_bank_deg",
                f"more than envelope.max_bank_deg ({math.degrees(envelope.max_bank_rad):g})",
                math.degrees(failure.max_bank_rad),
            )
    if envelope is not None and _is_number(capture_radius):
        turn_radius = envelope.min_turn_radius_m
        if float(capture_radius) < turn_radius:  # type: ignore[arg-type]
            out.add(
                "capture.radius_m",
                f"at least the turn radius {turn_radius:.0f} m (max_speed_mps / max_turn_rate)",
                capture_radius,
            )
    if out.lines:
        raise InputError(out.lines)
    assert envelope is not None and failure is not None and gains is not None
    return AircraftProfile(
        name=str(name),
        description=str(description),
        source=source,
        jsbsim_model=str(model),
        piston=engine == "piston",
        retract_gear=bool(retract),
        envelope=envelope,
        failure=failure,
        capture_radius_m=float(capture_radius),  # type: ignore[arg-type]
        gains=gains,
        measured=measured,
    )


def _check_envelope(env: EnvelopeSpec, out: _Collector) -> None:
    """Relations between envelope keys."""
    if not env.min_speed_mps < env.cruise_speed_mps < env.max_speed_mps:
        out.add(
            "envelope.cruise_speed_mps",
            f"between min_speed_mps ({env.min_speed_mps:g}) and max_speed_mps "
            f"({env.max_speed_mps:g})",
            env.cruise_speed_mps,
        )
    if env.max_bank_rad >= math.radians(75.0):
        out.add("envelope.max_bank_deg", "less than 75", math.degrees(env.max_bank_rad))
    for key, value in (
        ("max_climb_deg", env.max_climb_rad),
        ("max_descent_deg", env.max_descent_rad),
    ):
        if value >= math.radians(45.0):
            out.add(f"envelope.{key}", "less than 45", math.degrees(value))
    # The turn-rate limit must be flyable within the bank limit at every envelope speed.
    feasible = G_MPS2 * math.tan(env.max_bank_rad) / env.max_speed_mps
    if env.max_turn_rate_radps > feasible * (1.0 + 1e-9):
        out.add(
            "envelope.max_turn_rate_degps",
            f"at most g tan(max_bank) / max_speed = {math.degrees(feasible):.3f}",
            math.degrees(env.max_turn_rate_radps),
        )
    if not env.min_trim_alt_m <= env.reference_alt_m <= env.max_trim_alt_m:
        out.add(
            "envelope.reference_alt_m",
            f"within [min_trim_alt_m, max_trim_alt_m] = [{env.min_trim_alt_m:g}, "
            f"{env.max_trim_alt_m:g}]",
            env.reference_alt_m,
        )


def load_profile(name_or_path: str | Path) -> AircraftProfile:
    """Read and validate an aircraft profile.

    Parameters
    ----------
    name_or_path : str or Path
        A profile name (``"c172p"`` -> ``aircraft/c172p.toml``) or a file path.

    Raises
    ------
    InputError
        One line per problem, ``aircraft/x.toml: key: expected ..., got ...``.
    """
    path = resolve_profile_path(name_or_path)
    shown = _display_name(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        known = sorted(p.stem for p in aircraft_dir().glob("*.toml"))
        raise InputError(
            [
                f"{shown}: expected a readable aircraft profile "
                f"(known: {', '.join(known)}), got {err.strerror}"
            ]
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError([f"{shown}: expected valid TOML, got {err}"]) from None
    return parse_profile(data, path)


def profiles_for_agents(scenario: Scenario) -> list[AircraftProfile]:
    """The profile of every agent, in agent order (each file read once).

    Raises
    ------
    InputError
        If an agent names no aircraft or its profile is invalid.
    """
    cache: dict[str, AircraftProfile] = {}
    problems: list[str] = []
    profiles: list[AircraftProfile] = []
    source = scenario.source if scenario.source is not None else scenario.name
    for i, agent in enumerate(scenario.agents):
        if agent.aircraft is None:
            problems.append(
                problem(source, f"agents[{i}].aircraft", "an aircraft profile name", "nothing")
            )
            continue
        if agent.aircraft not in cache:
            try:
                cache[agent.aircraft] = load_profile(agent.aircraft)
            except InputError as err:
                problems.extend(err.problems)
                continue
        profiles.append(cache[agent.aircraft])
    if problems:
        raise InputError(problems)
    return profiles


def envelope_for_agents(scenario: Scenario) -> Envelope:
    """The :class:`~atm_dnf.state.Envelope` of every agent, one row per agent.

    Raises
    ------
    InputError
        If an agent names no aircraft or its profile is invalid.
    """
    return envelope_of_profiles(profiles_for_agents(scenario))


def envelope_of_profiles(profiles: list[AircraftProfile]) -> Envelope:
    """Stack the envelopes of ``profiles`` (one per agent) into an Envelope."""

    def col(attr: str) -> np.ndarray:
        return np.array([getattr(p.envelope, attr) for p in profiles], dtype=float)

    return Envelope(
        min_speed_mps=col("min_speed_mps"),
        cruise_speed_mps=col("cruise_speed_mps"),
        max_speed_mps=col("max_speed_mps"),
        max_bank_rad=col("max_bank_rad"),
        max_climb_rad=col("max_climb_rad"),
        max_descent_rad=col("max_descent_rad"),
        max_turn_rate_radps=col("max_turn_rate_radps"),
        max_elevation_rate_radps=col("max_elevation_rate_radps"),
        max_accel_mps2=col("max_accel_mps2"),
    )
