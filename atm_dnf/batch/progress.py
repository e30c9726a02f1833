"""A one-line progress bar for batch runs (stderr, no dependency).

On a terminal the line is redrawn in place; otherwise (logs, CI) a line is
printed about every 10 % so that the log stays short.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class ProgressBar:
    """Counts finished runs and draws ``[####....] 12/200 ok 11 failed 1 skipped 0``.

    Parameters
    ----------
    total : int
        Runs in the batch (skipped ones included).
    stream : text stream, optional
        Where to draw (default ``sys.stderr``).
    width : int
        Characters of the bar.
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.ok = self.failed = self.skipped = 0
        self.started = time.monotonic()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    @property
    def done(self) -> int:
        """Runs finished so far."""
        return self.ok + self.failed + self.skipped

    def update(self, status: str, skipped: bool = False) -> None:
        """Count one finished run (``status`` "ok" or "failed") and redraw."""
        if skipped:
            self.skipped += 1
        elif status == "ok":
            self.ok += 1
        else:
            self.failed += 1
        self.draw()

    def line(self) -> str:
        """The current progress line."""
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * self.width)
        elapsed = time.monotonic() - self.started
        ran = self.ok + self.failed
        remaining = self.total - self.done
        eta = elapsed / ran * remaining if ran else float("nan")
        eta_text = _clock(eta) if ran else "--:--"
        return (
            f"[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} "
            f"ok {self.ok} failed {self.failed} skipped {self.skipped} "
            f"elapsed {_clock(elapsed)} eta {eta_text}"
        )

    def draw(self) -> None:
        """Redraw (terminal) or print a line at each new 10 % (log)."""
        if self.tty:
            self.stream.write("\r" + self.line())
            if self.done >= self.total:
                self.stream.write("\n")
        else:
            decile = int(10 * self.done / self.total) if self.total else 10
            if decile != self._last_decile or self.done >= self.total:
                self._last_decile = decile
                self.stream.write(self.line() + "\n")
        self.stream.flush()
