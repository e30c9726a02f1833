"""``atm-dnf validate FILE...``: every check any command makes, on any input file.

Each file's kind is read from its content (:func:`detect_kind`), never from
its name or folder, by the top-level keys of its TOML table:

| kind | recognised by | checked by (what the command that reads it checks) |
|---|---|---|
| scenario | ``[[agents]]`` | :func:`atm_dnf.scenario.loader.load_scenario` (``run``) |
| study | ``[[scenarios]]`` or ``[[generators]]`` | :func:`atm_dnf.batch.study.load_study`: every run built and checked (``batch``) |
| aircraft profile | ``[jsbsim]`` or ``[envelope]`` | :func:`atm_dnf.profiles.load_profile` |
| search spec | ``[search]`` | :func:`atm_dnf.search.spec.load_search_spec` (``search``) |

A file with none of these keys is checked as a scenario (so that a scenario
missing its agents is told so); a file with the keys of two kinds is a
problem.

Prints ``FILE: ok (...)`` per valid file and returns 0; otherwise collects
the problems of every file into one :class:`InputError` (exit 2, one line
per problem on stderr). Warnings (settings the chosen kinds ignore) are
printed on stderr and do not change the exit code.
"""  # noqa: E501

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from atm_dnf.batch.study import load_study
from atm_dnf.errors import InputError
from atm_dnf.profiles import load_profile
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.search.spec import load_search_spec
from atm_dnf.validation.tables import read_toml


def _scenario(path: Path) -> str:
    return f"{load_scenario(path).n_agents} agents"


def _study(path: Path) -> str:
    study = load_study(path)
    return f"study, {len(study.runs)} runs"


def _profile(path: Path) -> str:
    load_profile(path)
    return "aircraft profile"


def _search_spec(path: Path) -> str:
    spec = load_search_spec(path)
    return f"search spec, {len(spec.resolvers)} resolvers x {spec.budget} evaluations"


@dataclass(frozen=True)
class FileKind:
    """One kind of input file: the top-level keys that mark it and its full check."""

    name: str
    markers: tuple[str, ...]
    check: Callable[[Path], str]  # raises InputError; returns the words of the ok line


KINDS = (
    FileKind("scenario", ("agents",), _scenario),
    FileKind("study", ("scenarios", "generators"), _study),
    FileKind("aircraft profile", ("jsbsim", "envelope"), _profile),
    FileKind("search spec", ("search",), _search_spec),
)
"""Every kind ``validate`` knows, in the order of :func:`detect_kind`'s fallback."""


def add_parser(subparsers: Any) -> None:
    """Register the ``validate`` subcommand."""
    parser = subparsers.add_parser(
        "validate",
        help="check scenario, study and aircraft profile files",
        description="Check scenario, study and aircraft profile files (the kind is read from "
        "each file's content); exit 0 if all are valid, 2 with one line per problem otherwise.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE", type=Path, help="TOML file(s)")
    parser.set_defaults(execute=execute)


def detect_kind(table: Mapping[str, Any], source: str) -> FileKind:
    """The kind of a file from its top-level keys (see the module docstring).

    Raises
    ------
    InputError
        When the keys of more than one kind are present.
    """
    matches = [kind for kind in KINDS if any(m in table for m in kind.markers)]
    if len(matches) > 1:
        found = ", ".join(
            f"{kind.name} ({', '.join(m for m in kind.markers if m in table)})" for kind in matches
        )
        raise InputError(
            [f"{source}: (file): expected the top-level keys of one kind of file, got {found}"]
        )
    return matches[0] if matches else KINDS[0]


def validate_file(path: Path) -> str:
    """Validate one file; return its ``ok`` line or raise :class:`InputError`."""
    kind = detect_kind(read_toml(path), str(path))
    return f"{path}: ok ({kind.check(path)})"


def execute(args: argparse.Namespace) -> int:
    """Validate every file; print ``ok`` lines, raise one InputError for all problems."""
    problems: list[str] = []
    for path in args.files:
        try:
            print(validate_file(path))
        except InputError as err:
            problems.extend(err.problems)
    if problems:
        raise InputError(problems)
    return 0
