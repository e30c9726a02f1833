"""``atm-dnf search SPEC.toml --out DIR [--budget N] [--jobs N] [--scheduler ADDR] [--seed S]``.

Validates the whole search spec first (exit 2, one line per problem, nothing
runs), claims ``DIR`` (exit 2 for a non-empty folder atm-dnf search did not
make, or another search's folder), then searches every resolver with the
spec's optimiser, each population evaluated as one batch on a local process
pool (or the Dask cluster at ``--scheduler``), with one progress line per
batch on stderr. Writes ``DIR/search_history.csv``,
``DIR/search_summary.json``, ``DIR/worst_<resolver>.toml`` and its run
folder, and ``DIR/search_convergence.png``. Running the same command again
after an interruption replays the recorded evaluations and finishes the
rest. Exit 0 when done, 3 when a worst case run again from its file did not
give the recorded objective exactly.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import add_no_plots_flag, add_pool_flags, non_negative_int, positive_int
from atm_dnf.errors import InputError


def add_parser(subparsers: Any) -> None:
    """Register the ``search`` subcommand."""
    parser = subparsers.add_parser(
        "search",
        help="search encounter parameters for the worst case of each resolver",
        description="Search a box of encounter (and scenario) parameters for the encounters "
        "that break each resolver, and write each worst case as a runnable scenario.",
    )
    parser.add_argument("spec", type=Path, metavar="SPEC", help="search spec TOML file")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="search folder")
    parser.add_argument(
        "--budget", type=positive_int, metavar="N", help="evaluations per resolver (search.budget)"
    )
    add_pool_flags(parser, "evaluate")
    parser.add_argument(
        "--seed", type=non_negative_int, metavar="S", help="optimiser seed (search.seed)"
    )
    add_no_plots_flag(parser)
    parser.set_defaults(execute=execute)


def execute(args: argparse.Namespace) -> int:
    """Validate, search, report; returns the exit code."""
    from atm_dnf.search.driver import run_search
    from atm_dnf.search.spec import load_search_spec

    if not args.spec.is_file():
        raise InputError(
            [f"{args.spec}: (file): expected a search spec TOML file, got no such file"]
        )
    spec = load_search_spec(args.spec, budget=args.budget, seed=args.seed)
    if args.scheduler:
        from atm_dnf.batch.engine import check_scheduler

        check_scheduler(args.scheduler)  # unreachable: one line, exit 2, nothing written
    where = args.scheduler if args.scheduler else f"{args.jobs} local process(es)"
    sys.stderr.write(
        f"search {spec.name}: {len(spec.resolvers)} resolver(s) x {spec.budget} evaluations "
        f"({spec.population} per batch) of {spec.objective} on {where}\n"
    )
    outcome = run_search(
        spec,
        args.out,
        jobs=args.jobs,
        scheduler=args.scheduler,
        progress=sys.stderr,
        figures=not args.no_plots,
    )
    print(f"search folder: {outcome.out}" + (" (resumed)" if outcome.resumed else ""))
    for resolver, best in outcome.worst.items():
        if best is None:
            print(f"  {resolver}: no evaluation completed")
            continue
        again = outcome.reproductions.get(resolver, {})
        check = "reproduced" if again.get("reproduced") else "NOT reproduced"
        print(
            f"  {resolver}: worst {spec.objective} = {best.objective:.6g} "
            f"-> {again.get('scenario')} ({check})"
        )
    return 0 if outcome.reproduced else 3
