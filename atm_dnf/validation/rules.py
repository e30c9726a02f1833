"""Checking one TOML value against a dataclass field: its type hint plus a :class:`Rule`.

The one rule style of every input file. A :class:`Rule` adds bounds, enum
choices and range order to what the dataclass type hint already says
(``float``, ``int``, ``str``, ``bool``, ``tuple[float, ...]``, ``X | None``);
:func:`check_value` returns the converted value or a :class:`Bad` with the
words of what was expected. Bounds apply to the number as the file writes it
(an angle in degrees when the key is ``*_deg``), so angle fields carry only
unit-free bounds (a sign).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

MISSING = object()
"""Marker for an absent key (shown as ``got nothing``)."""


def show(value: object) -> str:
    """A TOML-like rendering of a user value for a ``got ...`` text."""
    if value is MISSING:
        return "nothing"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return '"' + text.replace('"', '\\"') + '"'
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        inner = ", ".join(_show_item(v) for v in value[:6])
        more = ", ..." if len(value) > 6 else ""
        return f"[{inner}{more}]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _show_item(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (Mapping, list, tuple)):
        return "a table" if isinstance(value, Mapping) else "an array"
    return show(value)


def is_number(value: object) -> bool:
    """True for ints and floats (numpy scalars too) but not for booleans."""
    return (
        isinstance(value, numbers.Real) and not isinstance(value, bool) and not _is_np_bool(value)
    )


def is_integer(value: object) -> bool:
    """True for ints (numpy integers too) but not for booleans."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_np_bool(value: object) -> bool:
    return type(value).__name__ == "bool_"


@dataclass(frozen=True)
class Rule:
    """Constraints on one field beyond its type hint.

    Attributes
    ----------
    low, high : float or None
        Bounds; ``low_open`` / ``high_open`` make them strict.
    choices : tuple of str
        Allowed values of a string field (an enum).
    allow_inf : bool
        Accept +inf (e.g. an unlimited range).
    required : bool
        The key must be present.
    nonempty : bool
        A string must not be empty.
    probability : bool
        Shorthand wording for [0, 1].
    ordered : bool
        A vector must be non-decreasing (a ``[lo, hi]`` range of a random draw).
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    allow_inf: bool = False
    required: bool = False
    nonempty: bool = False
    probability: bool = False
    ordered: bool = False

    def describe_number(self, integer: bool, plural: bool = False) -> str:
        """Words for the expected number, e.g. ``"a positive number"``."""
        if self.probability:
            return "probabilities in [0, 1]" if plural else "a probability in [0, 1]"
        noun = ("integer" if integer else "number") + ("s" if plural else "")
        adjective = "" if integer or self.allow_inf else "finite "
        bounds = []
        if self.low == 0 and self.low_open and self.high is None:
            adjective = "positive "
        else:
            if self.low is not None:
                bounds.append(f"{'>' if self.low_open else '>='} {_num(self.low)}")
            if self.high is not None:
                bounds.append(f"{'<' if self.high_open else '<='} {_num(self.high)}")
        text = f"{adjective}{noun}" + (" " + " and ".join(bounds) if bounds else "")
        if plural:
            return text
        return ("an " if text[0] in "aeiou" else "a ") + text

    def in_bounds(self, x: float) -> bool:
        """True when ``x`` satisfies the bounds."""
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            return False
        return not (self.high is not None and (x >= self.high if self.high_open else x > self.high))


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


NO_RULE = Rule()


@dataclass(frozen=True)
class Bad:
    """A failed check: what was expected and, optionally, how to show what came."""

    expected: str
    got: str | None = None


def check_number(value: object, rule: Rule, integer: bool) -> object:
    """A scalar converted to float / int, or :class:`Bad`."""
    bad = Bad(rule.describe_number(integer))
    if integer:
        if not is_integer(value):
            return bad
        out: float | int = int(value)  # type: ignore[call-overload]
    else:
        if not is_number(value):
            return bad
        out = float(value)  # type: ignore[arg-type]
        if math.isnan(out) or (math.isinf(out) and not (rule.allow_inf and out > 0)):
            return bad
    return out if rule.in_bounds(out) else bad


def check_vector(value: object, n: int, rule: Rule) -> object:
    """An array of ``n`` finite numbers converted to a tuple of floats, or :class:`Bad`."""
    if rule.low is None and rule.high is None and not rule.probability and not rule.allow_inf:
        expected = f"{n} finite numbers"
    else:
        expected = f"{n} {rule.describe_number(integer=False, plural=True)}"
    if not isinstance(value, (list, tuple)):
        return Bad(expected)
    if len(value) != n:
        return Bad(expected, f"{len(value)}: {show(value)}")
    out: list[float] = []
    for item in value:
        converted = check_number(item, rule, integer=False)
        if isinstance(converted, Bad):
            return Bad(expected)
        out.append(float(converted))  # type: ignore[arg-type]
    if rule.ordered and any(b < a for a, b in itertools.pairwise(out)):
        return Bad(f"[lo, hi] with lo <= hi ({expected})", show(value))
    return tuple(out)


def check_string(value: object, rule: Rule) -> object:
    """A string (an enum when ``rule.choices`` is set), or :class:`Bad`."""
    if rule.choices:
        if isinstance(value, str) and value in rule.choices:
            return value
        return Bad("one of " + ", ".join(f'"{c}"' for c in rule.choices))
    if not isinstance(value, str) or (rule.nonempty and not value.strip()):
        return Bad("a non-empty string" if rule.nonempty else "a string")
    return value


def check_bool(value: object) -> object:
    """A boolean (TOML ``true`` / ``false``), or :class:`Bad`."""
    return value if isinstance(value, bool) else Bad("true or false")


def check_value(value: object, hint: Any, rule: Rule) -> object:
    """Check ``value`` against a simple type hint; the converted value or :class:`Bad`."""
    if hint is bool:
        return check_bool(value)
    if hint is int:
        return check_number(value, rule, integer=True)
    if hint is float:
        return check_number(value, rule, integer=False)
    if hint is str:
        return check_string(value, rule)
    args = getattr(hint, "__args__", ())
    if getattr(hint, "__origin__", None) is tuple and args and all(a is float for a in args):
        return check_vector(value, len(args), rule)
    raise TypeError(f"no checker for type hint {hint!r}")  # a new field type: extend here
