"""Argument types shared by the subcommands (argparse turns their errors into exit 2)."""

from __future__ import annotations

import argparse
import os


def _int_at_least(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    return _int_at_least(text, 0, "a non-negative integer")


def positive_int(text: str) -> int:
    """An integer >= 1 (job counts)."""
    return _int_at_least(text, 1, "a positive integer")


def add_overwrite_flag(parser: argparse.ArgumentParser) -> None:
    """``--overwrite``: replace a non-empty ``--out`` folder that atm-dnf would refuse."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the --out folder even if atm-dnf did not make it, or it holds another "
        "command's or study's output (the new folder is written beside it and swapped in)",
    )


def add_no_plots_flag(parser: argparse.ArgumentParser) -> None:
    """``--no-plots``: skip the figures (``atm-dnf plot FOLDER`` draws them later)."""
    parser.add_argument(
        "--no-plots",
        action="store_true",
        help="skip the figures (plots/); `atm-dnf plot FOLDER` draws them later",
    )


def add_pool_flags(parser: argparse.ArgumentParser, work: str) -> None:
    """``--jobs N`` (local worker processes) and ``--scheduler ADDRESS`` (a Dask cluster
    instead) for the commands that run many simulations; ``work`` says what runs there."""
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
        help=f"Dask scheduler address (tcp://HOST:PORT): {work} on that cluster instead",
    )
