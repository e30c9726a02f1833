"""Batch studies: many seeded runs on a local process pool or a Dask cluster.

:mod:`atm_dnf.batch.study` reads and validates a study file into runs,
:mod:`atm_dnf.batch.engine` runs them (skipping published ones),
:mod:`atm_dnf.batch.job` runs one and publishes its folder atomically.
The reports (``batch_summary.csv``, ``batch_groups.csv``, figures) are made by
:mod:`analysis.reports` from the published folders.
"""

from atm_dnf.batch.engine import run_batch
from atm_dnf.batch.study import RunSpec, Study, load_study, run_id

__all__ = ["RunSpec", "Study", "load_study", "run_batch", "run_id"]
