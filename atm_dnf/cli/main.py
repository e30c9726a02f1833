"""``atm-dnf`` command line: dispatch to one module per subcommand.

Each subcommand module in :data:`COMMAND_MODULES` provides
``add_parser(subparsers)`` and ``execute(args) -> int``. Exit codes: 0 ok,
2 invalid input (one line per problem on stderr, no traceback; includes a
refused ``--out`` folder and an unreachable ``--scheduler``), 3 a run failed
while simulating (the run folder says why), 4 the output could not be written
(disk full, I/O error: nothing half-published), 130 interrupted (Ctrl-C: one
line; a batch folder resumes).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from atm_dnf._version import __version__
from atm_dnf.errors import InputError, input_warnings_on
from atm_dnf.outputs import OutputWriteError

EXIT_OK = 0
EXIT_INPUT = 2
EXIT_RUN_FAILED = 3
EXIT_WRITE_FAILED = 4
EXIT_INTERRUPTED = 130

COMMAND_MODULES = (
    "atm_dnf.cli.validate",
    "atm_dnf.cli.run",
    "atm_dnf.cli.generate",
    "atm_dnf.cli.batch",
    "atm_dnf.cli.compare",
    "atm_dnf.cli.import_",
    "atm_dnf.cli.export",
    "atm_dnf.cli.search",
    "atm_dnf.cli.plot",
    "atm_dnf.cli.report",
)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"atm-dnf: {message} (see atm-dnf --help)\n")
        raise SystemExit(EXIT_INPUT)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every subcommand registered."""
    parser = _Parser(
        prog="atm-dnf",
        description="Decentralised conflict resolution with Dipolar Navigation Functions.",
    )
    parser.add_argument("--version", action="version", version=f"atm-dnf {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``atm-dnf`` and ``python -m atm_dnf``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with input_warnings_on():  # a setting that has no effect: one line on stderr
            code: int = args.execute(args)
    except InputError as err:
        for line in err.problems:
            sys.stderr.write(line + "\n")
        return EXIT_INPUT
    except OutputWriteError as err:
        sys.stderr.write(f"atm-dnf: {err.line}\n")
        return EXIT_WRITE_FAILED
    except KeyboardInterrupt:
        note = getattr(args, "interrupt_note", "")
        sys.stderr.write(f"atm-dnf: interrupted{'; ' + note if note else ''}\n")
        return EXIT_INTERRUPTED
    return code


if __name__ == "__main__":
    sys.exit(main())
