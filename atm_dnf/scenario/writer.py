"""Writing a :class:`Scenario` back as a ``schema_version = 1`` TOML file.

For scripts that generate encounters: ``parse_scenario(tomllib.loads(
scenario_to_toml(s))) == s`` holds exactly. Angles (``*_rad`` fields) are
written in degrees (``*_deg``) when some decimal degree value converts back
to the very same radian float, which is always the case for angles that were
read from degrees; otherwise (about one radian value in ten computed in
radians) the vector is written in radians under its ``*_rad`` key, which the
loader accepts too. Floats are written with ``repr`` (shortest exact form).
A small writer of our own: the standard library reads TOML but does not
write it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from atm_dnf.scenario.model import Scenario

_HEAD = ("schema_version", "name", "description")
_SKIPPED = {"source"}


def scenario_to_toml(scenario: Scenario, *, header: str = "", include_defaults: bool = True) -> str:
    """The TOML text of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        Any valid scenario.
    header : str
        Comment put at the top of the file (each line prefixed with ``# ``);
        scenario files open with their intent and expected outcome.
    include_defaults : bool
        Write every field (True, a self-contained record) or only those that
        differ from the dataclass defaults (False, shorter).

    Returns
    -------
    str
        UTF-8 TOML text ending with a newline.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    for name in _HEAD:
        lines.append(f"{name} = {_value(getattr(scenario, name))}")
    for f in dataclasses.fields(scenario):
        if f.name in _HEAD or f.name in _SKIPPED:
            continue
        value = getattr(scenario, f.name)
        if isinstance(value, tuple):
            for item in value:
                lines += ["", f"[[{f.name}]]", *_table_lines(item, f.name, include_defaults)]
        else:
            lines += ["", f"[{f.name}]", *_table_lines(value, f.name, include_defaults)]
    return "\n".join(lines) + "\n"


def save_scenario(
    scenario: Scenario, path: str | Path, *, header: str = "", include_defaults: bool = True
) -> Path:
    """Write ``scenario`` to ``path`` (parents created); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = scenario_to_toml(scenario, header=header, include_defaults=include_defaults)
    path.write_text(text, encoding="utf-8")
    return path


def _table_lines(obj: Any, prefix: str, include_defaults: bool) -> list[str]:
    """``key = value`` lines of one dataclass, then its arrays of tables."""
    lines: list[str] = []
    arrays: list[tuple[str, tuple[Any, ...]]] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None or (not include_defaults and _is_default(f, value)):
            continue
        if isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            arrays.append((f.name, value))
        elif isinstance(value, tuple) and not value and f.name == "intruders":
            continue
        elif dataclasses.is_dataclass(value):
            inner = ", ".join(
                f"{g.name} = {_value(getattr(value, g.name))}" for g in dataclasses.fields(value)
            )
            lines.append(f"{f.name} = {{ {inner} }}")
        elif f.name.endswith("_rad"):
            lines.append(_angle_line(f.name, value))
        else:
            lines.append(f"{f.name} = {_value(value)}")
    for name, items in arrays:
        for item in items:
            lines += ["", f"[[{prefix}.{name}]]", *_table_lines(item, f"{prefix}.{name}", True)]
    return lines


def _is_default(f: dataclasses.Field[Any], value: object) -> bool:
    if f.default is not dataclasses.MISSING:
        return bool(f.default == value)
    return False


def _angle_line(name: str, radians: tuple[float, ...]) -> str:
    degrees = [degrees_exact(x) for x in radians]
    if all(d is not None for d in degrees):
        return f"{name[: -len('_rad')]}_deg = {_value(tuple(degrees))}"
    return f"{name} = {_value(radians)}"


def degrees_exact(radians: float) -> float | None:
    """The shortest degree float ``d`` with ``math.radians(d) == radians``, or None."""
    centre = math.degrees(radians)
    candidates = [centre]
    low = high = centre
    for _ in range(4):
        low = math.nextafter(low, -math.inf)
        high = math.nextafter(high, math.inf)
        candidates += [low, high]
    exact = [d for d in candidates if math.radians(d) == radians]
    return min(exact, key=lambda d: len(repr(d))) if exact else None


def _value(value: object) -> str:
    """TOML literal of a scalar, string or tuple of scalars."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def _string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for char in text:
        if char in _ESCAPES:
            out.append(_ESCAPES[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04X}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'
