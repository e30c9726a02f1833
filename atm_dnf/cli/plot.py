"""``atm-dnf plot FOLDER [--out DIR] [--runs] [--overwrite]``: draw every figure of a folder.

``FOLDER`` is any folder atm-dnf writes, read through :mod:`atm_dnf.run.reader`
(never the simulator):

- a run folder (``states.csv``): its figures into ``FOLDER/plots`` or ``DIR``;
- a comparison (``kinematic/`` and ``jsbsim/`` run folders): each run's figures into
  ``FOLDER/<run>/plots`` (``DIR/<run>`` with ``--out``) and the overlay figures
  ``compare_*.png`` into ``FOLDER/plots`` (``DIR``);
- a batch folder (``batch_plan.json``): the batch figures into ``FOLDER/plots`` (``DIR``),
  and with ``--runs`` each run's figures into ``FOLDER/runs/<id>/plots``
  (``DIR/runs/<id>``).

Each figures folder is written beside its target and swapped in
(:mod:`atm_dnf.outputs`): a ``plots/`` folder that holds anything but PNG files, or a
non-empty ``DIR`` that atm-dnf did not make, is refused (exit 2) unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import add_overwrite_flag
from atm_dnf.errors import InputError

PLOTS = "plots"


def add_parser(subparsers: Any) -> None:
    """Register the ``plot`` subcommand."""
    parser = subparsers.add_parser(
        "plot",
        help="draw every figure of a run, comparison or batch folder",
        description="Draw the figures of a run folder, a comparison folder or a batch "
        "folder from its files (e.g. after --no-plots).",
    )
    parser.add_argument("folder", type=Path, metavar="FOLDER", help="run/compare/batch folder")
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="write the figures here (default FOLDER/plots)"
    )
    parser.add_argument(
        "--runs", action="store_true", help="batch folder: also draw each run's figures"
    )
    add_overwrite_flag(parser)
    parser.set_defaults(execute=execute)


def _only_pngs(folder: Path) -> bool:
    """Whether ``folder`` holds nothing but PNG files (figures atm-dnf drew) and its marker."""
    from atm_dnf.outputs import MARKER

    return folder.is_dir() and all(
        p.is_file() and (p.suffix == ".png" or p.name == MARKER) for p in folder.iterdir()
    )


def kind_of(folder: Path) -> str:
    """``"run"``, ``"compare"`` or ``"batch"``; InputError (exit 2) for anything else."""
    from atm_dnf.run.reader import is_complete

    if (folder / "states.csv").is_file():
        return "run"
    if (folder / "kinematic" / "states.csv").is_file() and is_complete(folder / "jsbsim"):
        return "compare"
    if (folder / "batch_plan.json").is_file():
        return "batch"
    raise InputError(
        [
            f"{folder}: FOLDER: expected a run folder (states.csv), a comparison "
            "(kinematic/ and jsbsim/) or a batch folder (batch_plan.json), got none of them"
        ]
    )


Draw = Callable[[Path], list[Path]]
"""Draws figures into the given folder and returns their paths."""


def _run_figures(run: Path) -> Draw:
    from analysis.plots import plot_run_folder

    return lambda work: plot_run_folder(run, out_dir=work)


def figure_sets(kind: str, folder: Path, runs: bool) -> list[tuple[Path, Path, Draw]]:
    """(folder's own figures folder, place under ``--out DIR``, drawer) of every figure set."""
    from atm_dnf.run.reader import is_complete

    if kind == "run":
        return [(folder / PLOTS, Path("."), _run_figures(folder))]
    if kind == "compare":
        from analysis.tracking import JSBSIM, KINEMATIC, OPEN_LOOP, write_comparison

        def overlay(work: Path) -> list[Path]:
            write_comparison(folder, plots_dir=work, table=False)
            return sorted(work.glob("compare_*.png"))

        sets = [
            (folder / name / PLOTS, Path(name), _run_figures(folder / name))
            for name in (KINEMATIC, JSBSIM, OPEN_LOOP)
            if is_complete(folder / name)
        ]
        return [*sets, (folder / PLOTS, Path("."), overlay)]
    from analysis.batch_plots import plot_batch
    from analysis.reports import collect

    def batch(work: Path) -> list[Path]:
        return plot_batch(collect(folder), work)

    sets = [(folder / PLOTS, Path("."), batch)]
    if runs:
        for run in sorted(p for p in (folder / "runs").glob("*") if is_complete(p)):
            sets.append((run / PLOTS, Path("runs") / run.name, _run_figures(run)))
    return sets


def execute(args: argparse.Namespace) -> int:
    """Draw the figures; print each path; 0 on success."""
    from atm_dnf.outputs import Owner, writing

    folder: Path = args.folder
    if not folder.is_dir():
        raise InputError([f"{folder}: FOLDER: expected a folder, got no such folder"])
    sets = figure_sets(kind_of(folder), folder, args.runs)
    written: list[Path] = []
    if args.out is None:  # each figures folder inside FOLDER, replaced whole
        for target, _, draw in sets:
            own = not target.exists() or _only_pngs(target)
            with writing(target, Owner("plot"), overwrite=args.overwrite, own=own) as work:
                written += [target / p.relative_to(work) for p in draw(work)]
    else:
        with writing(args.out, Owner("plot"), overwrite=args.overwrite) as work:
            for _, place, draw in sets:
                written += [args.out / p.relative_to(work) for p in draw(work / place)]
    for path in written:
        print(path)
    return 0
