"""The batch's progress bar: :class:`atm_dnf.progress.RunCounter` (tqdm on stderr).

Kept under this name for the batch engine's callers; new code (``search``) imports
:mod:`atm_dnf.progress` directly.
"""

from __future__ import annotations

from atm_dnf.progress import RunCounter as ProgressBar

__all__ = ["ProgressBar"]
