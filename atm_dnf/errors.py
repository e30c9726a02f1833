"""Errors that the command line turns into exit codes.

``InputError`` (exit 2) collects every problem found in user input, one line
each, in the form ``FILE: KEY: expected ..., got ...``. A run that fails while
simulating is not an input error: it is recorded in the run folder (exit 3).
"""

from __future__ import annotations

from collections.abc import Iterable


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


def problem(source: object, key: str, expected: str, got: object | None = None) -> str:
    """Format one problem line: ``source: key: expected X, got Y``."""
    text = f"{source}: {key}: expected {expected}"
    if got is not None:
        text += f", got {got!r}" if not isinstance(got, str) else f", got {got}"
    return text
