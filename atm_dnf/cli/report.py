"""``atm-dnf report DIR [--measures M,...]``: a batch's results as Markdown tables on stdout.

Reads ``DIR/batch_groups.csv`` and ``DIR/batch_compare.csv`` (written at the end of
``atm-dnf batch``) and prints two tables (:mod:`analysis.report_tables`): the outcome of
every setting (rates with their Wilson intervals, means with theirs) and the paired
comparisons between resolvers (McNemar for 0/1 measures, Wilcoxon otherwise). It writes
nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError

GROUPS = "batch_groups.csv"
COMPARE = "batch_compare.csv"


def add_parser(subparsers: Any) -> None:
    """Register the ``report`` subcommand."""
    parser = subparsers.add_parser(
        "report",
        help="print a batch folder's results as Markdown tables",
        description="Print a batch folder's outcome and paired-comparison tables (Markdown) "
        "from its batch_groups.csv and batch_compare.csv.",
    )
    parser.add_argument("folder", type=Path, metavar="DIR", help="batch folder")
    parser.add_argument(
        "--measures",
        metavar="M,...",
        help="comma-separated metrics of batch_groups.csv (default: losses of separation, "
        "goals reached, livelocks, closest approach)",
    )
    parser.set_defaults(execute=execute)


def _read(folder: Path, name: str) -> Any:
    import pandas as pd

    path = folder / name
    if not path.is_file():
        raise InputError(
            [
                f"{folder}: DIR: expected a batch folder with {name} (written when "
                f"`atm-dnf batch` ends; the same batch command finishes and writes it), "
                f"got no {name}"
            ]
        )
    try:
        return pd.read_csv(path)
    except (ValueError, OSError) as err:
        raise InputError([f"{path}: expected a CSV file written by atm-dnf, got {err}"]) from None


def execute(args: argparse.Namespace) -> int:
    """Print the tables; 0, or InputError (exit 2) for a folder without the reports."""
    from analysis.report_tables import DEFAULT_MEASURES, comparison_table, outcome_table

    folder: Path = args.folder
    group_rows = _read(folder, GROUPS)
    compare_rows = _read(folder, COMPARE)
    if "metric" not in group_rows.columns or "measure" not in compare_rows.columns:
        raise InputError([f"{folder}: expected atm-dnf's {GROUPS} and {COMPARE}, got other CSVs"])
    measures = DEFAULT_MEASURES
    if args.measures is not None:
        measures = tuple(m.strip() for m in args.measures.split(",") if m.strip())
        known = set(group_rows["metric"])
        unknown = [m for m in measures if m not in known]
        if unknown or not measures:
            raise InputError(
                [
                    f"--measures: expected metrics of {folder / GROUPS} "
                    f"({', '.join(sorted(known))}), got {', '.join(unknown) or 'none'}"
                ]
            )
    print(f"## {folder}: outcomes per setting (95 % intervals from {GROUPS})\n")
    print("\n".join(outcome_table(group_rows, measures)))
    lines = comparison_table(compare_rows, measures)
    if len(lines) > 2:
        print(f"\n## Paired comparisons (same encounters; from {COMPARE})\n")
        print("\n".join(lines))
    return 0
