"""The public :func:`atm_dnf.run_scenario`: one run into a folder, with the CLI's folder rules.

:func:`atm_dnf.run.execute.execute_run` writes wherever it is told (the batch engine and the
CLI decide ownership first); this wrapper makes the same decision as ``atm-dnf run``
(:func:`atm_dnf.outputs.writing`), so a script using the library cannot overwrite a folder
atm-dnf did not make: a non-empty foreign folder, or one holding another command's output,
is refused with :class:`atm_dnf.errors.InputError` before anything is touched; an earlier run
folder is replaced atomically; ``overwrite=True`` replaces any folder atomically.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from atm_dnf.outputs import Owner, writing
from atm_dnf.run.execute import RunOutcome, execute_run
from atm_dnf.scenario.model import Scenario


def run_scenario(
    scenario: Scenario, out_dir: str | Path, *, plots: bool = True, overwrite: bool = False
) -> RunOutcome:
    """Fly ``scenario`` and publish its run folder at ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`atm_dnf.load_scenario`).
    out_dir : path
        The run folder: new, empty, or an earlier run folder of atm-dnf (replaced).
    plots : bool
        Also draw the figures into ``out_dir/plots``.
    overwrite : bool
        Replace ``out_dir`` even if atm-dnf did not make it (atomically: the new folder
        is written beside it and swapped in).

    Returns
    -------
    RunOutcome
        ``out_dir`` is the published folder. A run that fails while simulating is
        published too, with what it logged and the reason (``status`` ``"failed"``).

    Raises
    ------
    atm_dnf.errors.InputError
        ``out_dir`` is refused; nothing was written.
    """
    with writing(
        out_dir, Owner("run", argv=("atm_dnf.run_scenario",)), overwrite=overwrite
    ) as work:
        outcome = execute_run(scenario, work, plots=plots)
    return dataclasses.replace(outcome, out_dir=Path(out_dir))
