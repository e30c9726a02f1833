"""Generator parameters: frozen dataclasses filled from a TOML table or ``key=value`` words.

Every encounter generator declares its parameters as a frozen dataclass whose
field names carry their units (``angle_deg``, ``t_cpa_s``). A field that is
``None`` by default takes a value relative to the world scale (documented on
the field). The bounds of each field are declared beside it, in the class's
``RULES`` (field name -> :class:`~atm_dnf.validation.rules.Rule`, the rule
style of every input file); relations between fields, if any, in its
``problems()`` method. :func:`parse_params` checks user values with
:mod:`atm_dnf.validation` and reports every problem at once. Ranges of random
draws are ``tuple[float, float]`` fields (``[lo, hi]`` in TOML, a rule with
``ordered=True`` asks ``lo <= hi``).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import NO_RULE, Bad, Rule, check_value, show

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

P = TypeVar("P")


def _strip_optional(hint: Any) -> tuple[Any, bool]:
    """``X | None`` -> (X, True); anything else -> (hint, False)."""
    args = typing.get_args(hint)
    if args and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1:
            return rest[0], True
    return hint, False


def parse_params(cls: type[P], values: Mapping[str, Any], source: str, prefix: str = "") -> P:
    """Build ``cls`` from user ``values``, raising :class:`InputError` on any problem.

    Parameters
    ----------
    cls : dataclass type
        The parameter dataclass of one generator.
    values : mapping
        Key -> TOML value. Unknown keys are errors.
    source : str
        Names the file or command in every problem line.
    prefix : str
        Key path prefix in problem lines (e.g. ``"sources[0].params."``).
    """
    problems = Problems(source)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    rules: dict[str, Rule] = getattr(cls, "RULES", {})
    kwargs: dict[str, Any] = {}
    for key in values:
        if key not in names:
            problems.add(prefix + key, "one of " + ", ".join(sorted(names)), f'unknown key "{key}"')
    for name in sorted(names & set(values)):
        hint, optional = _strip_optional(hints[name])
        value = values[name]
        if optional and (value is None or value == "none"):
            kwargs[name] = None
            continue
        checked = check_value(value, hint, rules.get(name, NO_RULE))
        if isinstance(checked, Bad):
            got = checked.got if checked.got is not None else show(value)
            problems.add(prefix + name, checked.expected, got)
            continue
        kwargs[name] = checked
    problems.raise_if_any()
    params = cls(**kwargs)
    relations = getattr(params, "problems", None)
    if relations is not None:
        for key, expected, got in relations():
            problems.add(prefix + key, expected, got)
    problems.raise_if_any()
    return params


def parse_words(words: list[str], source: str) -> dict[str, Any]:
    """``["angle_deg=90", "aircraft=c172p"]`` -> ``{"angle_deg": 90, "aircraft": "c172p"}``.

    Each value is read as a TOML value (numbers, booleans, ``[lo, hi]``
    arrays, quoted strings); anything that is not TOML is taken as a bare
    string.
    """
    problems = Problems(source)
    out: dict[str, Any] = {}
    for word in words:
        key, sep, text = word.partition("=")
        key = key.strip()
        if not sep or not key:
            problems.add(word, "a KEY=VALUE parameter", show(word))
            continue
        try:
            out[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text
    problems.raise_if_any()
    return out
