"""``atm-dnf compare SCENARIO --out DIR [--open-loop]``: the same planner on both flight models.

Writes ``DIR/kinematic`` and ``DIR/jsbsim`` run folders (and ``DIR/jsbsim_open_loop``
with ``--open-loop``: JSBSim flying the kinematic run's command history), then
``DIR/tracking.csv`` (one row per agent: deviation between the models, autopilot
tracking errors, time saturated, separation and arrival in each) and the overlay
figures ``DIR/plots/compare_*.png``. The scenario is validated as a JSBSim
scenario first (aircraft profiles, flyable policy): exit 2 if it is not. Exit 0
when every run completed, 3 when one failed while simulating (its folder says why;
``tracking.csv`` is still written from what was logged). ``DIR`` is written and
published as a whole (:mod:`atm_dnf.outputs`): a non-empty ``DIR`` that atm-dnf
did not make is refused (exit 2) unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import add_no_plots_flag, add_overwrite_flag, non_negative_int
from atm_dnf.progress import add_progress_flags


def add_parser(subparsers: Any) -> None:
    """Register the ``compare`` subcommand."""
    parser = subparsers.add_parser(
        "compare",
        help="run one scenario on the kinematic and the JSBSim model and compare them",
        description="Run the same planner on the kinematic model and on JSBSim 6-DOF aircraft; "
        "write both run folders, tracking.csv and overlay figures under DIR.",
    )
    parser.add_argument("scenario", type=Path, metavar="SCENARIO", help="scenario TOML file")
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="output folder (default runs/NAME_compare)"
    )
    parser.add_argument(
        "--open-loop",
        action="store_true",
        help="also replay the kinematic run's commands into JSBSim "
        "(tracking error without replanning)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, metavar="N", help="override simulation.seed"
    )
    add_no_plots_flag(parser)
    add_overwrite_flag(parser)
    add_progress_flags(parser)
    parser.set_defaults(execute=execute)


def execute(args: argparse.Namespace) -> int:
    """Run the ``compare`` subcommand; returns the exit code."""
    from atm_dnf.cli.run import load_with_overrides
    from atm_dnf.outputs import Owner, writing
    from atm_dnf.progress import progress_wanted
    from atm_dnf.run.comparison import run_comparison

    scenario = load_with_overrides(args.scenario, model="jsbsim", seed=args.seed)
    out = args.out if args.out is not None else Path("runs") / f"{scenario.name}_compare"
    args.interrupt_note = f"nothing was published, {out} is unchanged"
    with writing(out, Owner("compare"), overwrite=args.overwrite) as work:
        outcome = run_comparison(
            scenario,
            work,
            open_loop=args.open_loop,
            plots=not args.no_plots,
            show_progress=progress_wanted(args),
        )
    for name, status in outcome.statuses.items():
        reason = outcome.reasons[name]
        print(f"{name:17s} {out / name}  {status}{': ' + reason if reason else ''}")
    print(f"tracking:         {out / outcome.tracking_csv.name}")
    if outcome.exit_code != 0:
        sys.stderr.write("atm-dnf: a run failed while simulating (see its events.csv)\n")
    return outcome.exit_code
