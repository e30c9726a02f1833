"""``atm-dnf validate FILE...``: check scenario (and aircraft profile) files.

Prints ``FILE: ok (N agents)`` per valid scenario and returns 0; otherwise
collects the problems of every file into one :class:`InputError` (exit 2, one
line per problem on stderr). Aircraft profiles (a file directly in a folder
named ``aircraft/``, or one with a top-level ``[jsbsim]`` table) are checked by
``atm_dnf.aircraft_profiles.load_profile`` when that module provides it.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


def add_parser(subparsers: Any) -> None:
    """Register the ``validate`` subcommand."""
    parser = subparsers.add_parser(
        "validate",
        help="check scenario / aircraft profile files",
        description="Check scenario files (and aircraft profiles); exit 0 if all are valid, "
        "2 with one line per problem otherwise.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE", type=Path, help="TOML file(s)")
    parser.set_defaults(execute=execute)


def _profile_loader() -> Any | None:
    """``aircraft_profiles.load_profile`` if that module exists, else None."""
    try:
        module = importlib.import_module("atm_dnf.aircraft_profiles")
    except ModuleNotFoundError:
        return None
    return getattr(module, "load_profile", None)


def _looks_like_profile(path: Path) -> bool:
    """A path under ``aircraft/`` or a TOML file with a top-level ``[jsbsim]`` table."""
    if path.resolve().parent.name == "aircraft":
        return True
    try:
        with path.open("rb") as handle:
            data = tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False
    return isinstance(data.get("jsbsim"), dict)


def validate_file(path: Path) -> str:
    """Validate one file; return its ``ok`` line or raise :class:`InputError`."""
    from atm_dnf.scenario.loader import load_scenario

    load_profile = _profile_loader() if path.is_file() else None
    if load_profile is not None and _looks_like_profile(path):
        load_profile(path)
        return f"{path}: ok (aircraft profile)"
    scenario = load_scenario(path)
    return f"{path}: ok ({scenario.n_agents} agents)"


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
