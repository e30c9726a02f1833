"""``atm-dnf batch STUDY.toml --out DIR [--jobs N] [--scheduler ADDRESS]``.

Validates the whole study first (exit 2, one line per problem, nothing runs),
then runs every run not yet in ``DIR/runs`` on a local process pool (or on
the Dask cluster at ``--scheduler``), with a progress bar on stderr, and
writes ``DIR/batch_summary.csv``, ``DIR/batch_groups.csv`` and
``DIR/figures/``. Running the same command again after an interruption
finishes the rest. Exit 0 when every run completed, 3 when some run failed
(recorded with its reason in ``batch_summary.csv``; the others still ran).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import positive_int
from atm_dnf.errors import InputError


def add_parser(subparsers: Any) -> None:
    """Register the ``batch`` subcommand."""
    parser = subparsers.add_parser(
        "batch",
        help="run a study (many runs) on a process pool or a Dask cluster",
        description="Run every run of a study file and write the batch reports.",
    )
    parser.add_argument("study", type=Path, metavar="STUDY", help="study TOML file")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="batch folder")
    parser.add_argument(
        "--jobs",
        type=positive_int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="local worker processes (default: the number of CPUs)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address (tcp://HOST:PORT): run on that cluster instead",
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs recorded as failed"
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the batch figures")
    parser.set_defaults(execute=execute)


def execute(args: argparse.Namespace) -> int:
    """Validate, run, report; returns the exit code."""
    from analysis.reports import folder_metrics, write_reports
    from atm_dnf.batch import load_study, run_batch
    from atm_dnf.batch.progress import ProgressBar

    if not args.study.is_file():
        raise InputError([f"{args.study}: (file): expected a study TOML file, got no such file"])
    if args.out.exists() and not args.out.is_dir():
        raise InputError([f"{args.out}: --out: expected a folder, got an existing file"])
    study = load_study(args.study)
    where = args.scheduler if args.scheduler else f"{args.jobs} local process(es)"
    sys.stderr.write(f"study {study.name}: {len(study.runs)} runs on {where}\n")
    progress = ProgressBar(len(study.runs))
    records = run_batch(
        study,
        args.out,
        jobs=args.jobs,
        scheduler=args.scheduler,
        post=folder_metrics,
        progress=progress,
        retry_failed=args.retry_failed,
    )
    written = write_reports(args.out, figures=not args.no_figures)
    failed = [r for r in records if r.get("status") != "ok"]
    print(f"batch folder: {args.out} ({len(records)} runs, {len(failed)} failed)")
    for path in written:
        print(f"  {path}")
    for r in failed[:10]:
        sys.stderr.write(
            f"failed run {r['run_id']} ({r['labels'].get('encounter')}): {r['reason']}\n"
        )
    return 0 if not failed else 3
