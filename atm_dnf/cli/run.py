"""``atm-dnf run SCENARIO [--model kinematic|jsbsim] [--out DIR] [--seed N] [--overwrite]
[--mavlink-out udp:HOST:PORT [--speed FACTOR]]``.

Validates the scenario with the overrides applied (so ``--model jsbsim`` on
a scenario without aircraft profiles is refused with exit 2 before anything
runs), simulates it, writes the run folder and its figures, and prints where
they are. The folder is written beside ``DIR`` and swapped in
(:mod:`atm_dnf.outputs`): a non-empty ``DIR`` that atm-dnf did not make is
refused (exit 2) unless ``--overwrite``. Exit 0 when the run completed, 3 when
it failed while simulating (the run folder says why), 4 when the folder could
not be written (nothing published). ``--mavlink-out`` streams the MAVLink traffic
live to a ground station at ``--speed`` times real time
(:mod:`atm_dnf.transport.ground_station`); it needs MAVLink surveillance.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from atm_dnf.cli.arguments import add_no_plots_flag, add_overwrite_flag, non_negative_int
from atm_dnf.errors import InputError
from atm_dnf.progress import add_progress_flags
from atm_dnf.scenario.loader import parse_scenario, read_toml
from atm_dnf.scenario.model import Scenario
from atm_dnf.transport.ground_station import MavlinkOut, check_streamable


def add_parser(subparsers: Any) -> None:
    """Register the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="simulate one scenario and write its run folder",
        description="Simulate one scenario and write its run folder (CSV files, manifest, plots).",
    )
    parser.add_argument("scenario", type=Path, metavar="SCENARIO", help="scenario TOML file")
    parser.add_argument(
        "--model", choices=["kinematic", "jsbsim"], help="override simulation.model"
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="run folder (default runs/NAME[_MODEL])"
    )
    parser.add_argument(
        "--seed", type=non_negative_int, metavar="N", help="override simulation.seed"
    )
    add_no_plots_flag(parser)
    add_overwrite_flag(parser)
    add_progress_flags(parser)
    parser.add_argument(
        "--mavlink-out",
        type=_ground_station,
        metavar="udp:HOST:PORT",
        help="also stream the MAVLink traffic live to a ground station (MAVLink surveillance)",
    )
    parser.add_argument(
        "--speed",
        type=_speed_factor,
        metavar="FACTOR",
        help="pace of --mavlink-out: simulated seconds per wall-clock second (default 1)",
    )
    parser.set_defaults(execute=execute)


def _ground_station(text: str) -> MavlinkOut:
    try:
        return MavlinkOut.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _speed_factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite factor > 0, got {text!r}")
    return value


def load_with_overrides(
    path: Path, *, model: str | None = None, seed: int | None = None
) -> Scenario:
    """Read a scenario file, apply CLI overrides to its table, and validate the result."""
    mapping = read_toml(path)
    simulation = mapping.get("simulation", {})
    if isinstance(simulation, dict):  # anything else is reported by the loader
        simulation = dict(simulation)
        if model is not None:
            simulation["model"] = model
            if model == "jsbsim" and "speed_policy" not in simulation:
                simulation["speed_policy"] = "flyable"
        if seed is not None:
            simulation["seed"] = seed
        mapping = {**mapping, "simulation": simulation}
    return parse_scenario(mapping, path)


def default_out_dir(scenario: Scenario, model_overridden: bool) -> Path:
    """``runs/<name>`` or ``runs/<name>_<model>`` when the model was overridden."""
    suffix = f"_{scenario.simulation.model}" if model_overridden else ""
    return Path("runs") / f"{scenario.name}{suffix}"


def execute(args: argparse.Namespace) -> int:
    """Run the ``run`` subcommand; returns the exit code."""
    from atm_dnf.outputs import Owner, writing
    from atm_dnf.progress import SimulatedTime, progress_wanted
    from atm_dnf.run.execute import execute_run

    scenario = load_with_overrides(args.scenario, model=args.model, seed=args.seed)
    out = args.out if args.out is not None else default_out_dir(scenario, args.model is not None)
    mavlink_out = args.mavlink_out
    if mavlink_out is None and args.speed is not None:
        raise InputError(["--speed: paces --mavlink-out, which was not given"])
    if mavlink_out is not None:
        check_streamable(scenario)
        mavlink_out = replace(mavlink_out, speed=1.0 if args.speed is None else args.speed)
    args.interrupt_note = f"nothing was published, {out} is unchanged"
    duration_s = scenario.simulation.duration_s
    with (
        writing(out, Owner("run"), overwrite=args.overwrite) as work,
        SimulatedTime(duration_s, scenario.name, progress_wanted(args)) as bar,
    ):
        outcome = execute_run(
            scenario, work, plots=not args.no_plots, on_log=bar, mavlink_out=mavlink_out
        )
    outcome = dataclasses.replace(outcome, out_dir=out)
    print(f"run folder: {outcome.out_dir}")
    if not args.no_plots:
        print(f"figures:    {outcome.out_dir / 'plots'}")
    if outcome.exit_code != 0:
        sys.stderr.write(
            f"atm-dnf: run failed: {outcome.reason} (see {outcome.out_dir / 'events.csv'})\n"
        )
    else:
        print(f"status:     ok ({outcome.wall_time_s:.1f} s wall time)")
    return outcome.exit_code
