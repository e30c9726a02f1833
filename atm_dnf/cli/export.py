"""``atm-dnf export RUN_OR_SCENARIO --format scn|kml|czml [--out PATH]``.

- ``scn``: a BlueSky scenario creating the same aircraft
  (:mod:`atm_dnf.interop.bluesky_export`), from a scenario file or a run
  folder's resolved scenario.
- ``kml`` (Google Earth) and ``czml`` (Cesium): the tracks, goals and losses
  of separation of a run folder (:mod:`atm_dnf.interop.kml`,
  :mod:`atm_dnf.interop.czml`).

Default ``--out``: inside a run folder ``RUN/NAME.EXT``; beside a scenario
file ``SCENARIO.EXT``. An existing file is overwritten only if atm-dnf wrote
it. Problems: one line, exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError


def add_parser(subparsers: Any) -> None:
    """Register the ``export`` subcommand."""
    parser = subparsers.add_parser(
        "export",
        help="write a scenario or run for BlueSky, Google Earth or Cesium",
        description="Write a scenario or a run folder as a BlueSky scenario (scn), or a run "
        "folder's tracks for Google Earth (kml) or Cesium (czml).",
    )
    parser.add_argument(
        "source", type=Path, metavar="RUN_OR_SCENARIO", help="run folder or scenario TOML file"
    )
    parser.add_argument("--format", required=True, choices=["scn", "kml", "czml"])
    parser.add_argument("--out", type=Path, metavar="PATH", help="output file")
    parser.set_defaults(execute=execute)


def execute(args: argparse.Namespace) -> int:
    """Run ``atm-dnf export``; returns the exit code."""
    from atm_dnf.interop import bluesky_export, czml, kml
    from atm_dnf.interop.output import write_text_safely
    from atm_dnf.interop.run_tracks import read_run, run_tracks
    from atm_dnf.scenario.loader import load_scenario

    source: Path = args.source
    is_run = source.is_dir()
    if args.format == "scn":
        scenario = read_run(source)[0] if is_run else load_scenario(source)
        text = bluesky_export.scenario_to_scn(scenario, str(source))
        marker = bluesky_export.MARKER
    else:
        if not is_run:
            raise InputError(
                [
                    f"{source}: expected a run folder for --format {args.format} (the file shows "
                    "a flown run: atm-dnf run SCENARIO --out DIR first)"
                ]
            )
        scenario, states = read_run(source)
        tracks = run_tracks(scenario, states)
        writer = kml.run_to_kml if args.format == "kml" else czml.run_to_czml
        text = writer(tracks, str(source))
        marker = kml.MARKER
    if args.out is not None:
        out = args.out
    elif is_run:
        out = source / f"{scenario.name}.{args.format}"
    else:
        out = source.with_suffix(f".{args.format}")
    write_text_safely(out, text, marker, "--out")
    print(f"{out}: {args.format} of {scenario.n_agents} aircraft from {source}")
    return 0
