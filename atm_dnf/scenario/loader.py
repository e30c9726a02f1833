"""Scenario files (TOML, ``schema_version = 1``) to :class:`Scenario` values.

Pipeline position: ``scenarios/*.toml --load/validate--> Scenario``. Everything
the user wrote is checked here, and every problem of a file is reported at
once: :func:`load_scenario` and :func:`parse_scenario` raise one
:class:`~atm_dnf.errors.InputError` with a line per problem, in the form
``FILE: key.path: expected ..., got ...``. Array indices in key paths count
from 0 (``agents[0]`` is the first ``[[agents]]`` table).

The file keys are the field names of :mod:`atm_dnf.scenario.model`, except
that a ``*_rad`` field is written ``*_deg`` in degrees (``attitude_deg``,
``goal_attitude_deg``); ``*_rad`` in radians is accepted too (exactly one of
the two), so that :func:`atm_dnf.scenario.writer.scenario_to_toml` can write
any radian value back exactly. Absent keys take the dataclass defaults; an
agent's ``attitude_deg`` and ``goal_attitude_deg`` default to zeros.
Unknown keys are errors. Checks that relate several keys (rates dividing
``physics_hz``, overlapping agents, the workspace, aircraft profiles) live in
:mod:`atm_dnf.scenario.consistency`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError, problem
from atm_dnf.scenario.fields import MISSING, NO_RULE, Bad, Problems, Rule, check_value, show
from atm_dnf.scenario.model import (
    AgentSpec,
    BurstLoss,
    IntruderSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.scenario.writer import save_scenario, scenario_to_toml

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "SCHEMA_VERSION",
    "load_scenario",
    "parse_scenario",
    "save_scenario",
    "scenario_to_toml",
]

SCHEMA_VERSION = 1

INVALID = object()
"""Marker of a value that was present but failed its check (already reported)."""

KEYS_USED = "_keys_used"
"""Entry of a Parsed table: field name -> the TOML key the file used for it."""

Parsed = dict[str, Any]
"""Checked values of one table by field name; INVALID for bad ones, nested tables as Parsed."""


def _enum(*choices: str) -> Rule:
    return Rule(choices=choices)


_POSITIVE = Rule(low=0, low_open=True)
_NONNEGATIVE = Rule(low=0)
_PROBABILITY = Rule(low=0, high=1, probability=True)

RULES: dict[type, dict[str, Rule]] = {
    Scenario: {
        "schema_version": Rule(required=True),
        "name": Rule(required=True, nonempty=True),
    },
    World: {
        "radius_m": Rule(low=0, low_open=True, required=True),
        "origin_lat_deg": Rule(low=-90, high=90),
        "origin_lon_deg": Rule(low=-180, high=180),
    },
    SimulationSettings: {
        "model": _enum("kinematic", "jsbsim"),
        "speed_policy": _enum("paper", "flyable"),
        "duration_s": _POSITIVE,
        "physics_hz": _POSITIVE,
        "planner_hz": _POSITIVE,
        "log_hz": _POSITIVE,
        "autopilot_hz": _POSITIVE,
        "seed": _NONNEGATIVE,
        "after_capture": _enum("leave", "continue"),
        "arrival_radius_m": _POSITIVE,
        "arrival_angle_deg": Rule(low=0, low_open=True, high=180),
    },
    PlannerParams: {
        "resolver": _enum("dnf", "none", "mvp"),
        "collision_form": _enum("product", "relations"),
        "k": _POSITIVE,
        "eps_nh": _POSITIVE,
        "X": _POSITIVE,
        "Y": _POSITIVE,
        "k_u": _POSITIVE,
        "k_z": _POSITIVE,
        "k_phi": _POSITIVE,
        "eps": _POSITIVE,
        "sensing_radius_m": _POSITIVE,
        "relation_lambda": _POSITIVE,
        "relation_h": _POSITIVE,
        "max_relation_neighbours": Rule(low=1),
        "f_form": _enum("cubic", "quintic"),
        "workspace_form": _enum("paper", "smooth"),
        "u_bound": _POSITIVE,
        "capture_radius_m": _POSITIVE,
        "capture_heading_deg": Rule(low=0, low_open=True, high=180),
        "cruise_speed": _POSITIVE,
        "approach_gain_hz": _POSITIVE,
        "mvp_lookahead_s": _POSITIVE,
        "mvp_resolution_factor": _POSITIVE,
        "mvp_rpz_m": _POSITIVE,
        "mvp_hpz_m": _POSITIVE,
    },
    SurveillanceSettings: {
        "kind": _enum("ideal", "mavlink"),
        "message": _enum("ADSB_VEHICLE", "GLOBAL_POSITION_INT"),
        "rate_hz": _POSITIVE,
        "latency_s": _NONNEGATIVE,
        "jitter_s": _NONNEGATIVE,
        "drop_prob": _PROBABILITY,
        "position_noise_m": _NONNEGATIVE,
        "velocity_noise_mps": _NONNEGATIVE,
        "range_m": Rule(low=0, low_open=True, allow_inf=True),
        "max_age_s": _POSITIVE,
        "transport": _enum("memory", "udp"),
    },
    BurstLoss: {
        "p_good_to_bad": _PROBABILITY,
        "p_bad_to_good": _PROBABILITY,
        "drop_prob_bad": _PROBABILITY,
    },
    IntruderSpec: {
        "kind": Rule(choices=("ghost", "false_position"), required=True),
        "system_id": Rule(low=1, high=255),
        "target": Rule(nonempty=True),
        "start_s": _NONNEGATIVE,
        "rate_hz": _POSITIVE,
    },
    AgentSpec: {
        "id": Rule(required=True, nonempty=True),
        "radius_m": Rule(low=0, low_open=True, required=True),
        "position_m": Rule(required=True),
        "goal_m": Rule(required=True),
        "aircraft": Rule(nonempty=True),
        "speed_mps": _NONNEGATIVE,
    },
}
"""Constraints beyond the type hints of the dataclasses, by class and field."""

FALLBACKS: dict[tuple[type, str], object] = {
    (AgentSpec, "attitude_rad"): (0.0, 0.0, 0.0),
    (AgentSpec, "goal_attitude_rad"): (0.0, 0.0),
    (Scenario, "world"): {},
    (Scenario, "simulation"): {},
    (Scenario, "planner"): {},
    (Scenario, "surveillance"): {},
}
"""Values of dataclass fields without a default that a file may leave out."""

_SKIPPED_FIELDS = {(Scenario, "source")}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        A TOML file of ``schema_version = 1``.

    Returns
    -------
    Scenario
        With ``source`` set to ``path``.

    Raises
    ------
    InputError
        One line per problem: unreadable file, TOML syntax (with line and
        column), missing / unknown / ill-typed keys, inconsistent settings.
    """
    path = Path(path)
    return parse_scenario(read_toml(path), path)


def read_toml(path: Path) -> dict[str, Any]:
    """The table of a TOML file, or :class:`InputError` naming line and column."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(
            [f"{path}: (file): expected a readable TOML file, got {err.strerror or err}"]
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(
            [f"{path}: (file): expected UTF-8 text, got byte {raw[err.start]:#04x} at {err.start}"]
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError([_toml_syntax_problem(path, text, err)]) from None


def _toml_syntax_problem(path: Path, text: str, err: Exception) -> str:
    message = str(err)
    match = re.search(r"\s*\(at line (\d+), column (\d+)\)", message)
    if match:
        where = f"line {match.group(1)}, column {match.group(2)}"
        message = message[: match.start()] + message[match.end() :]
    else:
        lines = text.splitlines() or [""]
        where = f"line {len(lines)}, column {len(lines[-1]) + 1} (end of file)"
        message = re.sub(r"\s*\(at end of document\)", "", message)
    return f"{path}: {where}: expected valid TOML, got {message.strip().lower()}"


def parse_scenario(mapping: Mapping[str, Any], source: str | Path = "<scenario>") -> Scenario:
    """Validate a scenario table (as read from TOML) and build the Scenario.

    Parameters
    ----------
    mapping : mapping
        The top-level TOML table (arrays may be lists or tuples).
    source : str or Path
        How the input is named in problem lines; a Path is kept as
        ``Scenario.source``.

    Raises
    ------
    InputError
        Every problem found, one line each.
    """
    from atm_dnf.scenario.consistency import check_consistency

    problems = Problems(str(source))
    parsed = parse_table(Scenario, mapping, "", problems)
    if parsed is not INVALID:
        version = parsed.get("schema_version")
        if version not in (INVALID, None) and version != SCHEMA_VERSION:
            problems.lines.insert(
                0,
                problem(
                    problems.source,
                    "schema_version",
                    f"{SCHEMA_VERSION} (the version this atm-dnf reads)",
                    show(version),
                ),
            )
        check_consistency(parsed, problems)
    if problems.lines:
        raise InputError(problems.lines)
    scenario = build(Scenario, parsed)
    return dataclasses.replace(scenario, source=source if isinstance(source, Path) else None)


def toml_keys(cls: type) -> dict[str, str]:
    """TOML key -> field name of dataclass ``cls`` (``*_rad`` fields: ``*_deg`` and ``*_rad``)."""
    keys: dict[str, str] = {}
    for f in dataclasses.fields(cls):
        if (cls, f.name) in _SKIPPED_FIELDS:
            continue
        if f.name.endswith("_rad"):
            keys[f.name[: -len("_rad")] + "_deg"] = f.name
        keys[f.name] = f.name
    return keys


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _table_label(prefix: str) -> str:
    if not prefix:
        return "the top level"
    table = re.sub(r"\[\d+\]$", "", prefix)
    return f"[[{table}]]" if table != prefix else f"[{table}]"


def parse_table(cls: type, data: object, prefix: str, problems: Problems) -> Any:
    """Check one TOML table against dataclass ``cls``.

    Returns
    -------
    Parsed or INVALID
        Field name -> checked value for every key present (INVALID where
        the check failed); INVALID if ``data`` is not a table at all.
    """
    if not isinstance(data, Mapping):
        problems.add(prefix, "a table", show(data))
        return INVALID
    keys = toml_keys(cls)
    for key in data:
        if key not in keys:
            _unknown_key(str(key), keys, cls, prefix, problems)
    hints = typing.get_type_hints(cls)
    rules = RULES.get(cls, {})
    used: dict[str, str] = {}
    parsed: Parsed = {KEYS_USED: used}
    for f in dataclasses.fields(cls):
        if (cls, f.name) in _SKIPPED_FIELDS:
            continue
        rule = rules.get(f.name, NO_RULE)
        key, value = _lookup(f.name, data, prefix, problems)
        if value is INVALID:
            used[f.name] = key
            parsed[f.name] = INVALID
            continue
        if value is MISSING:
            if (cls, f.name) in FALLBACKS and isinstance(FALLBACKS[(cls, f.name)], dict):
                parsed[f.name] = parse_table(hints[f.name], {}, _join(prefix, key), problems)
            elif rule.required or (_has_no_default(f) and (cls, f.name) not in FALLBACKS):
                hint = hints[f.name]
                problems.add(
                    _join(prefix, key), _expected_of(hint, rule) + " (required)", "nothing"
                )
                parsed[f.name] = INVALID
            continue
        used[f.name] = key
        parsed[f.name] = _parse_value(value, hints[f.name], rule, _join(prefix, key), problems)
        if key.endswith("_deg") and f.name.endswith("_rad") and parsed[f.name] is not INVALID:
            parsed[f.name] = tuple(math.radians(x) for x in parsed[f.name])
    return parsed


def _has_no_default(f: dataclasses.Field[Any]) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _lookup(name: str, data: Mapping[str, Any], prefix: str, problems: Problems) -> tuple[str, Any]:
    """(key used, value) of field ``name``; handles the ``_deg`` / ``_rad`` pair."""
    if not name.endswith("_rad"):
        return name, data.get(name, MISSING)
    deg_key = name[: -len("_rad")] + "_deg"
    if deg_key in data and name in data:
        problems.add(_join(prefix, name), f"only one of {deg_key} and {name}", "both")
        return name, INVALID
    if name in data:
        return name, data[name]
    return deg_key, data.get(deg_key, MISSING)


def _unknown_key(
    key: str, keys: Mapping[str, str], cls: type, prefix: str, problems: Problems
) -> None:
    close = difflib.get_close_matches(key, list(keys), n=1, cutoff=0.6)
    if close:
        hint = f"did you mean {close[0]}?"
    else:
        hint = "one of " + ", ".join(keys)
    problems.add(
        _join(prefix, key), f"a known key of {_table_label(prefix)} ({hint})", "an unknown key"
    )


def _optional_inner(hint: Any) -> Any:
    """``X`` for ``X | None``, else ``hint``."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return hint


def _expected_of(hint: Any, rule: Rule) -> str:
    hint = _optional_inner(hint)
    if dataclasses.is_dataclass(hint):
        return "a table"
    if typing.get_origin(hint) is tuple and dataclasses.is_dataclass(typing.get_args(hint)[0]):
        return "an array of tables"
    result = check_value(MISSING, hint, rule)
    assert isinstance(result, Bad)
    return result.expected


def _parse_value(value: object, hint: Any, rule: Rule, key: str, problems: Problems) -> Any:
    hint = _optional_inner(hint)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return parse_table(hint, value, key, problems)
    args = typing.get_args(hint)
    if typing.get_origin(hint) is tuple and args and dataclasses.is_dataclass(args[0]):
        item_cls: type = typing.cast(type, args[0])
        if not isinstance(value, (list, tuple)):
            problems.add(key, f"an array of tables ([[{key}]])", show(value))
            return INVALID
        return [
            parse_table(item_cls, item, f"{key}[{i}]", problems) for i, item in enumerate(value)
        ]
    result = check_value(value, hint, rule)
    if isinstance(result, Bad):
        problems.add(key, result.expected, result.got if result.got is not None else show(value))
        return INVALID
    return result


def key_of(parsed: Any, name: str, prefix: str = "") -> str:
    """Key path of field ``name`` as the file spelled it (``attitude_deg`` or ``attitude_rad``)."""
    used = parsed.get(KEYS_USED, {}) if isinstance(parsed, dict) else {}
    default = name[: -len("_rad")] + "_deg" if name.endswith("_rad") else name
    return _join(prefix, used.get(name, default))


def field_value(cls: type, parsed: Any, name: str) -> Any:
    """The checked value of ``name`` in a Parsed table, its default when absent, or INVALID."""
    if parsed is INVALID:
        return INVALID
    if name in parsed:
        return parsed[name]
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            return FALLBACKS.get((cls, name), INVALID)
    raise KeyError(name)


def build(cls: type, parsed: Parsed) -> Any:
    """Dataclass ``cls`` from a Parsed table free of INVALID (nested tables built too)."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in parsed.items():
        if name == KEYS_USED:
            continue
        inner = _optional_inner(hints[name])
        if isinstance(inner, type) and dataclasses.is_dataclass(inner):
            kwargs[name] = build(inner, value)
        elif isinstance(value, list):
            item_cls = typing.get_args(inner)[0]
            kwargs[name] = tuple(build(item_cls, item) for item in value)
        else:
            kwargs[name] = value
    for (owner, name), fallback in FALLBACKS.items():
        if owner is cls and name not in kwargs and not isinstance(fallback, dict):
            kwargs[name] = fallback
    return cls(**kwargs)
