"""``atm-dnf batch STUDY.toml --out DIR [--jobs N] [--scheduler ADDRESS] [--no-ensembles]
[--overwrite]``.

Validates the whole study first (exit 2, one line per problem, nothing runs),
connects to the Dask scheduler at ``--scheduler`` (unreachable within
:data:`atm_dnf.batch.engine.SCHEDULER_TIMEOUT_S`: exit 2, nothing written),
then runs every run not yet in ``DIR/runs`` on a local process pool (or the
cluster), with a progress bar on stderr (a terminal, or ``--progress``), and
writes ``DIR/batch_summary.csv``, ``DIR/batch_groups.csv`` and ``DIR/plots/``.

``DIR`` is resumable (:mod:`atm_dnf.outputs`): running the same command again
after an interruption (Ctrl-C: exit 130) finishes the rest. ``DIR`` records the
study's content hash: another study there, or a non-empty folder atm-dnf did not
make, is refused (exit 2, nothing touched) unless ``--overwrite`` (the new batch is
then built beside ``DIR`` and swapped in at the end). Exit 0 when every run
completed, 3 when some run failed (recorded with its reason in
``batch_summary.csv``; the others still ran), 4 when the folder could not be
written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import add_no_plots_flag, add_overwrite_flag, add_pool_flags
from atm_dnf.errors import InputError
from atm_dnf.progress import add_progress_flags


def add_parser(subparsers: Any) -> None:
    """Register the ``batch`` subcommand."""
    parser = subparsers.add_parser(
        "batch",
        help="run a study (many runs) on a process pool or a Dask cluster",
        description="Run every run of a study file and write the batch reports.",
    )
    parser.add_argument("study", type=Path, metavar="STUDY", help="study TOML file")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="batch folder")
    add_pool_flags(parser, "run")
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs recorded as failed"
    )
    parser.add_argument(
        "--no-ensembles",
        action="store_true",
        help="fly every run alone (default: compatible kinematic runs fly as ensembles)",
    )
    add_no_plots_flag(parser)
    add_overwrite_flag(parser)
    add_progress_flags(parser)
    parser.set_defaults(execute=execute)


def _note(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        sys.stderr.write(text + "\n")


def execute(args: argparse.Namespace) -> int:
    """Validate, connect, run, report; returns the exit code."""
    from analysis.reports import folder_metrics, write_reports
    from atm_dnf.batch import load_study, run_batch
    from atm_dnf.batch.engine import (
        ENSEMBLE_MAX_RUNS,
        check_scheduler,
        make_executor,
        pending_runs,
        study_hash,
    )
    from atm_dnf.outputs import Owner, plan, writing
    from atm_dnf.progress import RunCounter, progress_wanted

    if not args.study.is_file():
        raise InputError([f"{args.study}: (file): expected a study TOML file, got no such file"])
    study = load_study(args.study)
    owner = Owner("batch", study_hash(study), source=str(args.study))
    resumed = plan(args.out, owner, overwrite=args.overwrite, resumable=True)  # refuse early
    if args.scheduler:
        check_scheduler(args.scheduler)  # unreachable: one line, exit 2, nothing written
    todo = pending_runs(study, args.out, args.retry_failed) if resumed.mode == "resume" else None
    n_todo = len(study.runs) if todo is None else len(todo)
    where = args.scheduler if args.scheduler else f"{args.jobs} local process(es)"
    if n_todo == 0:
        _note(args, f"study {study.name}: all {len(study.runs)} runs already in {args.out}")
    else:
        done = len(study.runs) - n_todo
        already = f" ({done} already in {args.out})" if done else ""
        _note(
            args,
            f"study {study.name}: {n_todo} of {len(study.runs)} runs to do{already} on {where}",
        )
    args.interrupt_note = f"{args.out} keeps the finished runs; the same command resumes it"
    with (
        make_executor(max(1, args.jobs), args.scheduler) as executor,  # unreachable: exit 2
        writing(args.out, owner, overwrite=args.overwrite, resumable=True) as work,
    ):
        # after the workers started: the bar's monitor thread would make the pool spawn
        progress = RunCounter(len(study.runs), progress_wanted(args))
        try:
            records = run_batch(
                study,
                work,
                post=folder_metrics,
                progress=progress,
                retry_failed=args.retry_failed,
                executor=executor,
                ensemble_runs=1 if args.no_ensembles else ENSEMBLE_MAX_RUNS,
            )
        finally:
            progress.close()
        written = write_reports(work, figures=not args.no_plots)
    failed = [r for r in records if r.get("status") != "ok"]
    print(f"batch folder: {args.out} ({len(records)} runs, {len(failed)} failed)")
    for path in written:
        print(f"  {args.out / path.relative_to(work)}")
    for r in failed[:10]:
        sys.stderr.write(
            f"failed run {r['run_id']} ({r['labels'].get('encounter')}): {r['reason']}\n"
        )
    return 0 if not failed else 3
