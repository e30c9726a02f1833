"""Aircraft profile files (``aircraft/<name>.toml``) to :class:`AircraftProfile` values.

A profile is data about one airframe: which JSBSim model flies it, the flight
envelope the ``flyable`` policy clips commands to (measured with JSBSim by
:mod:`atm_dnf.dynamics.jsbsim_envelope`, the raw measurements kept in the
``[measured]`` table), the limits beyond which a 6-DOF run is declared failed,
the default capture radius and the autopilot gains. :func:`load_profile`
validates everything and reports every problem at once, one line each:
``aircraft/x.toml: envelope.max_bank_deg: expected a positive number, got -3``.
Each key is checked with the scenario's rule style (:data:`PROFILE_SCHEMA`),
then the relations between keys (:func:`_check_relations`).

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
    [autopilot]   the fields of autopilot.AutopilotGains (gains per radian,
                  as named; no ``*_deg`` form)
    [measured]    free-form numbers with units in their names (documentation)

Angles may be given in radians under the field name (``max_bank_rad``)
instead of degrees, as in scenarios.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from atm_dnf.paths import aircraft_dir
from atm_dnf.profiles.model import (
    G_MPS2,
    AircraftProfile,
    CaptureSection,
    EnvelopeSpec,
    FailureLimits,
    JSBSimSection,
    ProfileFile,
)
from atm_dnf.state import Envelope
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import Rule, show
from atm_dnf.validation.tables import INVALID, Schema, build, parse_table, read_toml
from autopilot import AutopilotGains

SCHEMA_VERSION = 1

_POSITIVE = Rule(low=0, low_open=True)
_NONNEGATIVE = Rule(low=0)
_NUMBER = Rule()


def _gain_rule(name: str) -> Rule:
    return _POSITIVE if name.endswith("_time_s") else _NONNEGATIVE


PROFILE_SCHEMA = Schema(
    rules={
        ProfileFile: {
            "schema_version": Rule(required=True),
            "name": Rule(required=True, nonempty=True),
        },
        JSBSimSection: {
            "model": Rule(nonempty=True),
            "engine": Rule(choices=("piston", "jet")),
        },
        EnvelopeSpec: {
            f.name: _NUMBER if f.name.endswith("_alt_m") else _POSITIVE
            for f in dataclasses.fields(EnvelopeSpec)
        },
        FailureLimits: {
            "stall_alpha_rad": _POSITIVE,
            "min_speed_fraction": Rule(low=0, low_open=True, high=1),
            "max_bank_rad": _POSITIVE,
            "max_pitch_rad": _POSITIVE,
            "min_pitch_rad": Rule(high=0, high_open=True),
            "min_agl_m": _NONNEGATIVE,
        },
        CaptureSection: {"radius_m": _POSITIVE},
        AutopilotGains: {f.name: _gain_rule(f.name) for f in dataclasses.fields(AutopilotGains)},
    },
    radians_only=frozenset({AutopilotGains}),
)
"""The profile format, as :mod:`atm_dnf.validation.tables` reads it."""


def display_name(path: Path) -> str:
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
    problems = Problems(display_name(source))
    parsed = parse_table(PROFILE_SCHEMA, ProfileFile, data, "", problems)
    if parsed is not INVALID:
        version = parsed.get("schema_version")
        if version not in (INVALID, None) and version != SCHEMA_VERSION:
            expected = f"{SCHEMA_VERSION} (the version this atm-dnf reads)"
            problems.insert_first("schema_version", expected, show(version))
    if len(problems):
        problems.raise_if_any()
    file: ProfileFile = build(PROFILE_SCHEMA, ProfileFile, parsed)
    _check_relations(file, problems)
    problems.raise_if_any()
    return AircraftProfile(
        name=file.name,
        description=file.description,
        source=source,
        jsbsim_model=file.jsbsim.model,
        piston=file.jsbsim.engine == "piston",
        retract_gear=file.jsbsim.retract_gear,
        envelope=file.envelope,
        failure=file.failure,
        capture_radius_m=file.capture.radius_m,
        gains=file.autopilot,
        measured=dict(file.measured),
    )


def _check_relations(file: ProfileFile, problems: Problems) -> None:
    """Relations between keys (each key already passed alone)."""
    env, fail = file.envelope, file.failure
    if not env.min_speed_mps < env.cruise_speed_mps < env.max_speed_mps:
        problems.add(
            "envelope.cruise_speed_mps",
            f"between min_speed_mps ({env.min_speed_mps:g}) and max_speed_mps "
            f"({env.max_speed_mps:g})",
            show(env.cruise_speed_mps),
        )
    if env.max_bank_rad >= math.radians(75.0):
        problems.add("envelope.max_bank_deg", "less than 75", _deg(env.max_bank_rad))
    for key, value in (
        ("max_climb_deg", env.max_climb_rad),
        ("max_descent_deg", env.max_descent_rad),
    ):
        if value >= math.radians(45.0):
            problems.add(f"envelope.{key}", "less than 45", _deg(value))
    # The turn-rate limit must be flyable within the bank limit at every envelope speed.
    feasible = G_MPS2 * math.tan(env.max_bank_rad) / env.max_speed_mps
    if env.max_turn_rate_radps > feasible * (1.0 + 1e-9):
        problems.add(
            "envelope.max_turn_rate_degps",
            f"at most g tan(max_bank) / max_speed = {math.degrees(feasible):.3f}",
            _deg(env.max_turn_rate_radps),
        )
    if not env.min_trim_alt_m <= env.reference_alt_m <= env.max_trim_alt_m:
        problems.add(
            "envelope.reference_alt_m",
            f"within [min_trim_alt_m, max_trim_alt_m] = [{env.min_trim_alt_m:g}, "
            f"{env.max_trim_alt_m:g}]",
            show(env.reference_alt_m),
        )
    if fail.max_bank_rad <= env.max_bank_rad:
        problems.add(
            "failure.max_bank_deg",
            f"more than envelope.max_bank_deg ({math.degrees(env.max_bank_rad):g})",
            _deg(fail.max_bank_rad),
        )
    turn_radius = env.min_turn_radius_m
    if file.capture.radius_m < turn_radius:
        problems.add(
            "capture.radius_m",
            f"at least the turn radius {turn_radius:.0f} m (max_speed_mps / max_turn_rate)",
            show(file.capture.radius_m),
        )


def _deg(radians: float) -> str:
    return f"{math.degrees(radians):.6g}"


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
    shown = Path(display_name(path))
    if not path.is_file():
        known = sorted(p.stem for p in aircraft_dir().glob("*.toml"))
        problems = Problems(str(shown))
        problems.add(
            "(file)", f"a readable aircraft profile (known: {', '.join(known)})", "no such file"
        )
        problems.raise_if_any()
    return parse_profile(read_toml(path), path)


def envelope_of_profiles(profiles: Sequence[AircraftProfile]) -> Envelope:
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
