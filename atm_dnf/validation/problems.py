"""The one collector of problem lines (and warnings) for one input file.

Every check of user input adds to a :class:`Problems` and never raises by
itself, so that a file's problems are all reported at once. A problem line
is ``SOURCE: KEY: expected WHAT, got WHAT-CAME`` (:func:`atm_dnf.errors.problem`);
a warning line is ``SOURCE: KEY: warning: TEXT``. Warnings do not stop
anything: :meth:`Problems.raise_if_any` raises for problems only and hands
the warnings to :func:`warnings.warn` as :class:`~atm_dnf.errors.InputWarning`,
which the command line prints on stderr, one line each.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable

from atm_dnf.errors import InputError, InputWarning, problem


class Problems:
    """Problem and warning lines of one source, in the order found, each once.

    Parameters
    ----------
    source : str
        How the file is named in every line (as the user typed it).
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []
        self.warnings: list[str] = []

    def add(self, key: str, expected: str, got: object | None = None) -> None:
        """Record ``source: key: expected ..., got ...`` (a string ``got`` as it is)."""
        self._append(self.lines, problem(self.source, key, expected, got))

    def extend(self, lines: Iterable[str]) -> None:
        """Record lines that are already formatted (e.g. of another file)."""
        for line in lines:
            self._append(self.lines, line)

    def insert_first(self, key: str, expected: str, got: object | None = None) -> None:
        """Record a problem ahead of the others (e.g. a wrong ``schema_version``)."""
        line = problem(self.source, key, expected, got)
        if line not in self.lines:
            self.lines.insert(0, line)

    def warn(self, key: str, text: str) -> None:
        """Record the warning ``source: key: warning: text``."""
        self._append(self.warnings, f"{self.source}: {key}: warning: {text}")

    def merge(self, other: Problems) -> None:
        """Take over the problems and warnings of ``other``."""
        self.extend(other.lines)
        for line in other.warnings:
            self._append(self.warnings, line)

    def raise_if_any(self) -> None:
        """Emit the warnings; raise :class:`InputError` if there is any problem."""
        for line in self.warnings:
            warnings.warn(line, InputWarning, stacklevel=2)
        self.warnings.clear()
        if self.lines:
            raise InputError(self.lines)

    def __len__(self) -> int:
        return len(self.lines)

    @staticmethod
    def _append(lines: list[str], line: str) -> None:
        if line not in lines:
            lines.append(line)
