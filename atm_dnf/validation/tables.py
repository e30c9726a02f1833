"""A TOML table checked field by field against a frozen dataclass, then built into it.

The one table checker of every input file (scenarios, aircraft profiles,
generator parameters). A :class:`Schema` names, per dataclass, the
:class:`~atm_dnf.validation.rules.Rule` of each field, the values of fields
without a default that a file may leave out (``fallbacks``) and fields that
are never read from a file (``skipped``).

Keys are the field names, except for angles: a field ``*_rad`` (``*_radps``)
is written ``*_deg`` (``*_degps``) in degrees, or under its own name in
radians, exactly one of the two; the value is converted to radians. Unknown
keys are problems, with the closest known key as a hint. Nested dataclasses
are sub-tables, ``tuple[Dataclass, ...]`` arrays of tables, ``dict[str,
float]`` free tables of numbers.

:func:`parse_table` returns a :data:`Parsed` mapping (field name -> checked
value, :data:`INVALID` where a check failed) so that checks relating several
keys can run on whatever passed, and :func:`build` makes the dataclass once
there is no problem left.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import MISSING, NO_RULE, Bad, Rule, check_number, check_value, show

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

INVALID = object()
"""Marker of a value that was present but failed its check (already reported)."""

KEYS_USED = "_keys_used"
"""Entry of a Parsed table: field name -> the TOML key the file used for it."""

Parsed = dict[str, Any]
"""Checked values of one table by field name; INVALID for bad ones, nested tables as Parsed."""

UNIT_PAIRS = (("_radps", "_degps"), ("_rad", "_deg"))
"""(field suffix in radians, key suffix in degrees), longest first."""


@dataclass(frozen=True)
class Schema:
    """What a file format adds to its dataclasses' type hints.

    Attributes
    ----------
    rules : mapping
        Dataclass -> field name -> Rule (absent: :data:`NO_RULE`).
    fallbacks : mapping
        (dataclass, field) -> value of a field without a default that a file
        may leave out; ``{}`` for a sub-table that may be left out whole.
    skipped : frozenset
        (dataclass, field) pairs never read from a file.
    radians_only : frozenset
        Dataclasses whose ``*_rad`` fields take no ``*_deg`` key (gains per radian).
    """

    rules: Mapping[type, Mapping[str, Rule]]
    fallbacks: Mapping[tuple[type, str], object] = field(default_factory=dict)
    skipped: frozenset[tuple[type, str]] = frozenset()
    radians_only: frozenset[type] = frozenset()

    def rule(self, cls: type, name: str) -> Rule:
        """The rule of field ``name`` of ``cls``."""
        return self.rules.get(cls, {}).get(name, NO_RULE)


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


def degree_key(schema: Schema, cls: type, name: str) -> str | None:
    """The degree key of field ``name`` (``attitude_deg`` for ``attitude_rad``), or None."""
    if cls in schema.radians_only:
        return None
    for rad, deg in UNIT_PAIRS:
        if name.endswith(rad):
            return name[: -len(rad)] + deg
    return None


def toml_keys(schema: Schema, cls: type) -> dict[str, str]:
    """TOML key -> field name of dataclass ``cls`` (angle fields: both keys)."""
    keys: dict[str, str] = {}
    for f in dataclasses.fields(cls):
        if (cls, f.name) in schema.skipped:
            continue
        deg = degree_key(schema, cls, f.name)
        if deg is not None:
            keys[deg] = f.name
        keys[f.name] = f.name
    return keys


def join(prefix: str, key: str) -> str:
    """``prefix.key`` (just ``key`` at the top level)."""
    return f"{prefix}.{key}" if prefix else key


def _table_label(prefix: str) -> str:
    if not prefix:
        return "the top level"
    table = re.sub(r"\[\d+\]$", "", prefix)
    return f"[[{table}]]" if table != prefix else f"[{table}]"


def parse_table(schema: Schema, cls: type, data: object, prefix: str, problems: Problems) -> Any:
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
    keys = toml_keys(schema, cls)
    for key in data:
        if key not in keys:
            _unknown_key(str(key), keys, prefix, problems)
    hints = typing.get_type_hints(cls)
    used: dict[str, str] = {}
    parsed: Parsed = {KEYS_USED: used}
    for f in dataclasses.fields(cls):
        if (cls, f.name) in schema.skipped:
            continue
        rule = schema.rule(cls, f.name)
        deg = degree_key(schema, cls, f.name)
        key, value = _lookup(f.name, deg, data, prefix, problems)
        if value is INVALID:
            used[f.name] = key
            parsed[f.name] = INVALID
            continue
        fallback = schema.fallbacks.get((cls, f.name), MISSING)
        if value is MISSING:
            if isinstance(fallback, dict) and not fallback:
                parsed[f.name] = parse_table(schema, hints[f.name], {}, join(prefix, key), problems)
            elif rule.required or (_has_no_default(f) and fallback is MISSING):
                problems.add(
                    join(prefix, key),
                    _expected_of(hints[f.name], rule) + " (required)",
                    "nothing",
                )
                parsed[f.name] = INVALID
            continue
        used[f.name] = key
        checked = _parse_value(schema, value, hints[f.name], rule, join(prefix, key), problems)
        if key == deg and checked is not INVALID and checked is not None:
            checked = (
                tuple(math.radians(x) for x in checked)
                if isinstance(checked, tuple)
                else math.radians(checked)
            )
        parsed[f.name] = checked
    return parsed


def _has_no_default(f: dataclasses.Field[Any]) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _lookup(
    name: str, deg: str | None, data: Mapping[str, Any], prefix: str, problems: Problems
) -> tuple[str, Any]:
    """(key used, value) of field ``name``; handles the degree / radian pair."""
    if deg is None:
        return name, data.get(name, MISSING)
    if deg in data and name in data:
        problems.add(join(prefix, name), f"only one of {deg} and {name}", "both")
        return name, INVALID
    if name in data:
        return name, data[name]
    return deg, data.get(deg, MISSING)


def _unknown_key(key: str, keys: Mapping[str, str], prefix: str, problems: Problems) -> None:
    close = difflib.get_close_matches(key, list(keys), n=1, cutoff=0.6)
    hint = f"did you mean {close[0]}?" if close else "one of " + ", ".join(keys)
    problems.add(
        join(prefix, key), f"a known key of {_table_label(prefix)} ({hint})", "an unknown key"
    )


def optional_inner(hint: Any) -> Any:
    """``X`` for ``X | None``, else ``hint``."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return hint


def _is_number_table(hint: Any) -> bool:
    origin = typing.get_origin(hint)
    return origin in (dict, Mapping) and typing.get_args(hint) == (str, float)


def _expected_of(hint: Any, rule: Rule) -> str:
    hint = optional_inner(hint)
    if dataclasses.is_dataclass(hint) or _is_number_table(hint):
        return "a table"
    if typing.get_origin(hint) is tuple and dataclasses.is_dataclass(typing.get_args(hint)[0]):
        return "an array of tables"
    result = check_value(MISSING, hint, rule)
    assert isinstance(result, Bad)
    return result.expected


def _parse_value(
    schema: Schema, value: object, hint: Any, rule: Rule, key: str, problems: Problems
) -> Any:
    hint = optional_inner(hint)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return parse_table(schema, hint, value, key, problems)
    args = typing.get_args(hint)
    if typing.get_origin(hint) is tuple and args and dataclasses.is_dataclass(args[0]):
        item_cls: type = typing.cast(type, args[0])
        if not isinstance(value, (list, tuple)):
            problems.add(key, f"an array of tables ([[{key}]])", show(value))
            return INVALID
        return [
            parse_table(schema, item_cls, item, f"{key}[{i}]", problems)
            for i, item in enumerate(value)
        ]
    if _is_number_table(hint):
        return _number_table(value, rule, key, problems)
    result = check_value(value, hint, rule)
    if isinstance(result, Bad):
        problems.add(key, result.expected, result.got if result.got is not None else show(value))
        return INVALID
    return result


def _number_table(value: object, rule: Rule, key: str, problems: Problems) -> Any:
    """A free table of numbers (``dict[str, float]``), each checked by ``rule``."""
    if not isinstance(value, Mapping):
        problems.add(key, "a table of numbers", show(value))
        return INVALID
    out: dict[str, float] = {}
    for name, item in value.items():
        checked = check_number(item, rule, integer=False)
        if isinstance(checked, Bad):
            problems.add(join(key, str(name)), checked.expected, show(item))
        else:
            out[str(name)] = float(checked)  # type: ignore[arg-type]
    return out if len(out) == len(value) else INVALID


def given(parsed: Any, name: str) -> bool:
    """True when the file wrote field ``name`` (and ``parsed`` is a table)."""
    return isinstance(parsed, dict) and name in parsed


def key_of(schema: Schema, cls: type, parsed: Any, name: str, prefix: str = "") -> str:
    """Key path of field ``name`` as the file spelled it (``attitude_deg`` or ``attitude_rad``)."""
    used = parsed.get(KEYS_USED, {}) if isinstance(parsed, dict) else {}
    default = degree_key(schema, cls, name) or name
    return join(prefix, used.get(name, default))


def field_value(schema: Schema, cls: type, parsed: Any, name: str) -> Any:
    """The checked value of ``name`` in a Parsed table, its default when absent, or INVALID."""
    if parsed is INVALID:
        return INVALID
    if name in parsed:
        return parsed[name]
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
            return schema.fallbacks.get((cls, name), INVALID)
    raise KeyError(name)


def field_default(cls: type, name: str) -> Any:
    """The dataclass default of field ``name`` (MISSING if it has none)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
            return MISSING
    raise KeyError(name)


def build(schema: Schema, cls: type, parsed: Parsed) -> Any:
    """Dataclass ``cls`` from a Parsed table free of INVALID (nested tables built too)."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in parsed.items():
        if name == KEYS_USED:
            continue
        inner = optional_inner(hints[name])
        if isinstance(inner, type) and dataclasses.is_dataclass(inner):
            kwargs[name] = build(schema, inner, value)
        elif isinstance(value, list):
            item_cls = typing.get_args(inner)[0]
            kwargs[name] = tuple(build(schema, item_cls, item) for item in value)
        else:
            kwargs[name] = value
    for (owner, name), fallback in schema.fallbacks.items():
        if owner is cls and name not in kwargs and not isinstance(fallback, dict):
            kwargs[name] = fallback
    return cls(**kwargs)
