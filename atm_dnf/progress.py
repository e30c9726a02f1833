"""Progress bars on stderr (tqdm) for long work: runs, comparisons, batches, searches.

Shown only when stderr is a terminal or ``--progress`` was given, never with ``--quiet``
(:func:`progress_wanted`); a hidden bar costs nothing but its counter. Two shapes:

- :class:`SimulatedTime`: one run, counting simulated seconds (``run``, ``compare``); it is
  the ``on_log(t_s)`` callback of :class:`atm_dnf.run.simulation.Simulation`.
- :class:`RunCounter`: many runs, counting finished ones as ok / failed / skipped
  (``batch``, and ``search`` through the same call).

Every CLI command adds the two flags with :func:`add_progress_flags`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

from tqdm import tqdm


def add_progress_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--progress`` and ``--quiet`` to a subcommand parser."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--progress",
        action="store_true",
        help="show progress on stderr even when it is not a terminal",
    )
    group.add_argument("--quiet", action="store_true", help="no progress and no notes on stderr")


def progress_wanted(args: argparse.Namespace, stream: TextIO | None = None) -> bool:
    """Whether to draw progress: ``--progress``, or stderr a terminal, and not ``--quiet``."""
    if getattr(args, "quiet", False):
        return False
    if getattr(args, "progress", False):
        return True
    stream = stream if stream is not None else sys.stderr
    return bool(getattr(stream, "isatty", lambda: False)())


def _bar(
    total: float,
    desc: str,
    unit: str,
    enabled: bool,
    stream: TextIO | None,
    bar_format: str | None = None,
) -> Any:
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        bar_format=bar_format,
        disable=not enabled,
        file=stream if stream is not None else sys.stderr,
        dynamic_ncols=True,
        leave=True,
        mininterval=0.5,
    )


TIME_FORMAT = (
    "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]"
)


class SimulatedTime:
    """A bar over one run's simulated time.

    Parameters
    ----------
    duration_s : float
        Simulated duration of the run [s] (the bar's total).
    desc : str
        Label (the scenario or run name).
    enabled : bool
        Draw it (see :func:`progress_wanted`).
    stream : text stream, optional
        Default ``sys.stderr``.
    """

    def __init__(
        self, duration_s: float, desc: str, enabled: bool, stream: TextIO | None = None
    ) -> None:
        self.enabled = enabled
        self.duration_s = float(duration_s)
        self.bar = _bar(self.duration_s, desc, "s", enabled, stream, TIME_FORMAT)

    def __call__(self, t_s: float) -> None:
        """Advance the bar to simulated time ``t_s`` [s]."""
        if self.enabled:
            self.bar.n = min(float(t_s), self.duration_s)
            self.bar.update(0)  # redraws at most every ``mininterval``

    def close(self) -> None:
        """Finish the line."""
        self.bar.close()

    def __enter__(self) -> SimulatedTime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RunCounter:
    """A bar over the runs of a batch (or a search): ``ok``, ``failed``, ``skipped``.

    Parameters
    ----------
    total : int
        Runs in the batch (skipped ones included).
    enabled : bool
        Draw it.
    stream : text stream, optional
        Default ``sys.stderr``.
    desc : str
        Label.
    """

    def __init__(
        self, total: int, enabled: bool = True, stream: TextIO | None = None, desc: str = "runs"
    ) -> None:
        self.total = total
        self.ok = self.failed = self.skipped = 0
        self.bar = _bar(total, desc, "run", enabled, stream)

    @property
    def done(self) -> int:
        """Runs finished so far."""
        return self.ok + self.failed + self.skipped

    def update(self, status: str, skipped: bool = False) -> None:
        """Count one finished run (``status`` "ok" or "failed")."""
        if skipped:
            self.skipped += 1
        elif status == "ok":
            self.ok += 1
        else:
            self.failed += 1
        self.bar.set_postfix(ok=self.ok, failed=self.failed, skipped=self.skipped, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        """Finish the line."""
        self.bar.close()
