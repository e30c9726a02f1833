"""Writing a :class:`Scenario` back as a ``schema_version = 1`` TOML file (with tomli-w).

For scripts that generate encounters and for the run folder's
``scenario.toml``: ``parse_scenario(tomllib.loads(scenario_to_toml(s))) == s``
holds exactly. :func:`scenario_table` turns the dataclasses into the TOML
table (key order: the fields' order; ``None`` fields left out, as TOML has no
null); tomli-w writes it (floats as ``repr``, the shortest exact form, so
every float reads back bit for bit), and vectors of numbers are then put on
one line each. Angles (``*_rad`` fields) are written
in degrees (``*_deg``) when some decimal degree value converts back to the
very same radian float, which is always the case for angles that were read
from degrees; otherwise (about one radian value in ten computed in radians)
the vector is written in radians under its ``*_rad`` key, which the loader
accepts too. A header comment, if given, opens the file.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import tomli_w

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
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    body = tomli_w.dumps(scenario_table(scenario, include_defaults=include_defaults))
    return comment + ("\n" if comment else "") + _one_line_vectors(body)


_VECTOR = re.compile(r"\[\n((?:    [^\[\]\n\"]+,\n)+)\]")
"""An array tomli-w wrote one item per line, of items without brackets or quotes."""


def _one_line_vectors(text: str) -> str:
    """``[\\n    1.0,\\n    2.0,\\n]`` -> ``[1.0, 2.0]`` (numbers and booleans only).

    tomli-w puts every array item on its own line; a position reads better on
    one. Items with brackets or quotes are left as tomli-w wrote them.
    """
    return _VECTOR.sub(
        lambda m: (
            "[" + ", ".join(item.strip().rstrip(",") for item in m.group(1).splitlines()) + "]"
        ),
        text,
    )


def save_scenario(
    scenario: Scenario, path: str | Path, *, header: str = "", include_defaults: bool = True
) -> Path:
    """Write ``scenario`` to ``path`` (parents created); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = scenario_to_toml(scenario, header=header, include_defaults=include_defaults)
    path.write_text(text, encoding="utf-8")
    return path


def scenario_table(scenario: Scenario, *, include_defaults: bool = True) -> dict[str, Any]:
    """The TOML table of ``scenario`` (parsing it gives the scenario back exactly)."""
    table: dict[str, Any] = {name: getattr(scenario, name) for name in _HEAD}
    for f in dataclasses.fields(scenario):
        if f.name in _HEAD or f.name in _SKIPPED:
            continue
        value = getattr(scenario, f.name)
        if isinstance(value, tuple):
            table[f.name] = [_table(item, include_defaults) for item in value]
        else:
            table[f.name] = _table(value, include_defaults)
    return table


def _table(obj: Any, include_defaults: bool) -> dict[str, Any]:
    """One dataclass as a TOML table (nested dataclasses as sub-tables)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None or (not include_defaults and _is_default(f, value)):
            continue
        if isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            out[f.name] = [_table(item, True) for item in value]
        elif isinstance(value, tuple) and not value and f.name == "intruders":
            continue
        elif dataclasses.is_dataclass(value):
            out[f.name] = _table(value, True)
        elif f.name.endswith("_rad"):
            key, written = _angle(f.name, value)
            out[key] = written
        else:
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def _is_default(f: dataclasses.Field[Any], value: object) -> bool:
    if f.default is not dataclasses.MISSING:
        return bool(f.default == value)
    return False


def _angle(name: str, radians: tuple[float, ...]) -> tuple[str, list[float]]:
    """(key, values): degrees under ``*_deg`` when exact, else radians under ``*_rad``."""
    degrees = [degrees_exact(x) for x in radians]
    if all(d is not None for d in degrees):
        return name[: -len("_rad")] + "_deg", [float(d) for d in degrees if d is not None]
    return name, list(radians)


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
