"""The text of a BlueSky ``.scn`` file: timed command lines and BlueSky's value syntax.

As BlueSky 1.1.1 reads it (``bluesky.stack.simstack.readscn``), in the same
order: a stripped line shorter than 10 characters or starting with ``#`` is
skipped (a short continuation line too); a line ending in ``\\`` continues on
the next; then ``#`` starts a comment; one command per line,
``HH:MM:SS.hh>COMMAND arg, arg ...``;
arguments are separated by commas and/or blanks. Values follow
``bluesky.tools.misc``: an altitude is ``FLnnn`` (hundreds of feet) or feet;
a speed is a Mach number when it lies in (0.1, 1) or carries an ``M``
(``M.78``, ``M0.78``), otherwise knots of calibrated airspeed; a heading is
degrees true (a trailing ``M`` would be magnetic, which needs BlueSky's
magnetic model and is refused); latitude and longitude are decimal degrees,
optionally with ``N``/``S``/``E``/``W`` and ``'`` separated minutes and seconds.

Every parser raises :class:`ScnValueError` with what was expected; the
importer turns it into one line naming the file, the line and the command.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from atm_dnf.interop.bluesky_units import FL_M, kt_to_mps
from atm_dnf.units import ft_to_m


class ScnValueError(ValueError):
    """A value of a ``.scn`` command that cannot be read (the message says what was expected)."""


@dataclass(frozen=True)
class ScnCommand:
    """One timed command line of a ``.scn`` file.

    Attributes
    ----------
    line_no : int
        1-based line number in the file (the first line of a continued command).
    time_s : float
        Time stamp [s].
    name : str
        Command name, upper case.
    args : tuple of str
        The arguments as written.
    text : str
        The command as written (after the ``>``), for messages.
    """

    line_no: int
    time_s: float
    name: str
    args: tuple[str, ...]
    text: str


_MIN_LINE = 10  # BlueSky skips stripped lines shorter than this (even continuation lines)
_TIME = re.compile(r"^\s*(\d+):(\d+):(\d+(?:\.\d*)?)\s*$")
_SPLIT = re.compile(r"[\s,]+")


def read_commands(path: Path) -> list[ScnCommand]:
    """Every timed command of a ``.scn`` file, in file order.

    Raises
    ------
    ScnValueError
        With ``"line N: ..."`` for a line that is not ``HH:MM:SS.hh>COMMAND``
        (BlueSky prints and skips such lines; an import must not guess).
    OSError
        If the file cannot be read.
    """
    commands: list[ScnCommand] = []
    pending = ""
    start = 0
    for number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.strip()
        if len(line) < _MIN_LINE or line[0] == "#":  # as BlueSky: short lines are skipped
            continue
        if not pending:
            start = number
        line = pending + line
        if line.endswith("\\"):
            pending = line[:-1].strip() + " "
            continue
        pending = ""
        commands.append(parse_line(line.split("#", 1)[0].strip(), start))
    if pending:
        commands.append(parse_line(pending.split("#", 1)[0].strip(), start))
    return commands


def parse_line(line: str, line_no: int) -> ScnCommand:
    """One ``HH:MM:SS.hh>COMMAND args`` line (comment already removed)."""
    stamp, sep, text = line.partition(">")
    match = _TIME.match(stamp)
    if not sep or match is None:
        raise ScnValueError(f"line {line_no}: expected HH:MM:SS.hh>COMMAND, got {line!r}")
    hours, minutes, seconds = match.groups()
    words = [w for w in _SPLIT.split(text.strip()) if w]
    if not words:
        raise ScnValueError(f"line {line_no}: expected a command after '>', got {line!r}")
    return ScnCommand(
        line_no=line_no,
        time_s=int(hours) * 3600.0 + int(minutes) * 60.0 + float(seconds),
        name=words[0].upper(),
        args=tuple(words[1:]),
        text=text.strip(),
    )


def parse_altitude_m(text: str) -> float:
    """``FLnnn`` or feet -> metres."""
    upper = text.upper()
    try:
        if upper.startswith("FL") and len(upper) >= 4:
            return int(upper[2:]) * FL_M
        return ft_to_m(float(upper))
    except ValueError:
        raise ScnValueError(f"expected an altitude in ft or FLnnn, got {text!r}") from None


def parse_speed(text: str) -> tuple[str, float]:
    """A speed as BlueSky reads it: ``("mach", M)`` or ``("cas", metres per second)``."""
    upper = text.upper()
    try:
        value = float(upper.replace("M0.", ".").replace("M", ".").replace("..", "."))
    except ValueError:
        raise ScnValueError(f"expected a speed in kts (CAS) or Mach, got {text!r}") from None
    if 0.1 < value < 1.0 or "M" in upper:
        return "mach", value
    return "cas", kt_to_mps(value)


def parse_heading_deg(text: str) -> float:
    """Degrees true (an optional trailing ``T``); magnetic headings are refused."""
    upper = text.upper()
    if upper.endswith("M"):
        raise ScnValueError(
            f"expected a true heading in degrees (magnetic is not supported), got {text!r}"
        )
    try:
        return float(upper.removesuffix("T")) % 360.0
    except ValueError:
        raise ScnValueError(f"expected a heading in degrees, got {text!r}") from None


def _angle(text: str, positive: str, negative: str, what: str) -> float:
    upper = text.upper()
    try:
        return float(upper)
    except ValueError:
        pass
    sign = 1.0
    if upper[:1] in (positive, negative):
        sign = -1.0 if upper[0] == negative else 1.0
        upper = upper[1:]
    if upper.startswith("-"):
        sign, upper = -sign, upper[1:]
    parts = [p for p in upper.replace('"', "'").replace("\u00b0", "'").split("'") if p]
    try:
        if not parts:
            raise ValueError(text)
        return sign * sum(abs(float(p)) / 60.0**k for k, p in enumerate(parts))
    except ValueError:
        raise ScnValueError(f"expected a {what} in degrees, got {text!r}") from None


def parse_lat_deg(text: str) -> float:
    """Latitude: decimal degrees, ``N``/``S`` prefix, ``'``-separated minutes and seconds."""
    value = _angle(text, "N", "S", "latitude")
    if not -90.0 <= value <= 90.0:
        raise ScnValueError(f"expected a latitude in [-90, 90] degrees, got {text!r}")
    return value


def parse_lon_deg(text: str) -> float:
    """Longitude: decimal degrees, ``E``/``W`` prefix, ``'``-separated minutes and seconds."""
    value = _angle(text, "E", "W", "longitude")
    if not -360.0 <= value <= 360.0:
        raise ScnValueError(f"expected a longitude in degrees, got {text!r}")
    return (value + 180.0) % 360.0 - 180.0


def looks_like_lat(text: str) -> bool:
    """True if ``text`` reads as a latitude (BlueSky's test for a lat/lon pair)."""
    try:
        parse_lat_deg(text)
    except ScnValueError:
        return False
    return True


def format_time(time_s: float) -> str:
    """``HH:MM:SS.hh`` of a time [s]."""
    hundredths = round(time_s * 100.0)
    seconds, hs = divmod(hundredths, 100)
    minutes, ss = divmod(seconds, 60)
    hh, mm = divmod(minutes, 60)
    return f"{hh:02d}:{mm:02d}:{ss:02d}.{hs:02d}"
