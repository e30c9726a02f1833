"""``atm-dnf import bluesky FILE.scn --out SCENARIO.toml [--profile TYPE=NAME ...]``.

Reads a BlueSky scenario (:mod:`atm_dnf.interop.bluesky_import`), writes it as
a scenario TOML file with the project's writer, and validates the text with
the project's loader before writing, so the file is exactly one that
``atm-dnf validate`` accepts. Ignored view and run commands are listed in one
warning on stderr. Problems: one line each naming the file, the line number
and the command; exit 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError
from atm_dnf.paths import aircraft_dir

IMPORT_MARKER = "imported by atm-dnf from the BlueSky scenario"
"""Text of the header of every imported scenario (only such files are overwritten)."""


def add_parser(subparsers: Any) -> None:
    """Register the ``import`` subcommand."""
    parser = subparsers.add_parser(
        "import",
        help="turn another tool's scenario file into an atm-dnf scenario",
        description="Read a BlueSky .scn scenario and write an atm-dnf scenario TOML file "
        "(validated); aircraft types map to profiles by the table in "
        "atm_dnf/interop/aircraft_types.py.",
    )
    parser.add_argument("format", choices=["bluesky"], help="format of FILE")
    parser.add_argument("file", type=Path, metavar="FILE", help="BlueSky scenario (.scn)")
    parser.add_argument("--out", type=Path, required=True, metavar="SCENARIO.toml")
    parser.add_argument(
        "--profile",
        action="append",
        default=[],
        metavar="TYPE=NAME",
        help="fly BlueSky type TYPE with the profile aircraft/NAME.toml (repeatable)",
    )
    parser.set_defaults(execute=execute)


def profile_overrides(items: list[str]) -> dict[str, str]:
    """``TYPE=NAME`` arguments -> {TYPE: NAME}; NAME must be a profile in ``aircraft/``."""
    known = sorted(p.stem for p in aircraft_dir().glob("*.toml"))
    out: dict[str, str] = {}
    problems = []
    for item in items:
        actype, sep, name = item.partition("=")
        if not sep or not actype.strip() or name.strip() not in known:
            problems.append(
                f"--profile {item}: expected TYPE=NAME with NAME one of {', '.join(known)}"
            )
            continue
        out[actype.strip().upper()] = name.strip()
    if problems:
        raise InputError(problems)
    return out


def execute(args: argparse.Namespace) -> int:
    """Run ``atm-dnf import``; returns the exit code."""
    from atm_dnf.interop.bluesky_import import import_scn
    from atm_dnf.interop.output import write_text_safely
    from atm_dnf.scenario.loader import parse_scenario
    from atm_dnf.scenario.writer import scenario_to_toml

    try:  # Python 3.11+
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]

    result = import_scn(args.file, profile_overrides(args.profile))
    text = scenario_to_toml(result.scenario, header=result.header)
    parse_scenario(tomllib.loads(text), source=args.out)  # what validate would reject
    if result.ignored:
        sys.stderr.write(
            f"atm-dnf: warning: {args.file}: ignored view/run commands: "
            f"{', '.join(result.ignored)}\n"
        )
    if result.notes:
        sys.stderr.write(f"atm-dnf: warning: {args.file}: {'; '.join(result.notes)}\n")
    write_text_safely(args.out, text, IMPORT_MARKER, "--out")
    print(f"{args.out}: {result.scenario.n_agents} aircraft imported from {args.file}")
    return 0
