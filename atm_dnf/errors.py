"""Errors and warnings that the command line turns into exit codes and stderr lines.

``InputError`` (exit 2) collects every problem found in user input, one line
each, in the form ``FILE: KEY: expected ..., got ...``. ``InputWarning`` is a
setting that has no effect (``FILE: KEY: warning: ...``): printed on stderr,
nothing stops. A run that fails while simulating is not an input error: it is
recorded in the run folder (exit 3). Problems are collected by
:class:`atm_dnf.validation.problems.Problems`.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TextIO


class InputError(Exception):
    """Invalid user input: scenario, study, aircraft profile or CLI argument.

    Parameters
    ----------
    problems : iterable of str
        One self-contained line per problem, naming the file and the key.
    """

    def __init__(self, problems: Iterable[str]) -> None:
        self.problems = [p.replace("\n", " ") for p in problems]
        super().__init__("\n".join(self.problems))


class InputWarning(UserWarning):
    """A setting of the input that the chosen kind ignores (one line, see module doc)."""


def problem(source: object, key: str, expected: str, got: object | None = None) -> str:
    """Format one problem line: ``source: key: expected X, got Y``."""
    text = f"{source}: {key}: expected {expected}"
    if got is not None:
        text += f", got {got!r}" if not isinstance(got, str) else f", got {got}"
    return text


@contextmanager
def input_warnings_on(stream: TextIO | None = None) -> Iterator[None]:
    """Within the block, every :class:`InputWarning` is one line on ``stream`` (stderr).

    The same line is shown once per block (a study repeats a warning for
    every run it builds); other warnings keep Python's handling.
    """
    out = sys.stderr if stream is None else stream
    shown: set[str] = set()
    previous = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        if not issubclass(category, InputWarning):
            previous(message, category, filename, lineno, file, line)
            return
        text = str(message).replace("\n", " ")
        if text not in shown:
            shown.add(text)
            out.write(text + "\n")

    with warnings.catch_warnings():
        warnings.simplefilter("always", InputWarning)
        warnings.showwarning = show
        yield
