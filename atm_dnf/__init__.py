"""atm-dnf: a study harness for decentralised air-traffic conflict resolution.

Pipeline: scenario -> simulation (surveillance -> DNF planner per aircraft ->
flight model) -> run folder -> analysis. See ``docs/architecture.md``.

The public API, each name imported on first use so that ``import atm_dnf``
(and reading a run folder) never loads the simulator:

``load_scenario(path) -> Scenario``
    Read and validate a scenario TOML file (:func:`atm_dnf.scenario.loader.load_scenario`).
``run_scenario(scenario, out_dir, *, plots=True, overwrite=False) -> RunOutcome``
    Fly it and publish its run folder under ``atm-dnf run``'s folder rules: a folder
    atm-dnf did not make is refused unless ``overwrite`` (:func:`atm_dnf.run.public.run_scenario`).
``read_run_folder(path) -> RunFolder``
    Read a run folder back (:func:`atm_dnf.run.reader.read_run_folder`).

Example
-------
>>> import atm_dnf
>>> sc = atm_dnf.load_scenario("scenarios/headon_2agents.toml")  # doctest: +SKIP
>>> outcome = atm_dnf.run_scenario(sc, "out/headon")  # doctest: +SKIP
>>> atm_dnf.read_run_folder(outcome.out_dir).pairs  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from atm_dnf._version import __version__

_PUBLIC = {
    "load_scenario": ("atm_dnf.scenario.loader", "load_scenario"),
    "run_scenario": ("atm_dnf.run.public", "run_scenario"),
    "read_run_folder": ("atm_dnf.run.reader", "read_run_folder"),
}
"""Public name -> (module, attribute) that defines it (imported on first access)."""

__all__ = ["__version__", "load_scenario", "read_run_folder", "run_scenario"]

if TYPE_CHECKING:
    from atm_dnf.run.public import run_scenario
    from atm_dnf.run.reader import read_run_folder
    from atm_dnf.scenario.loader import load_scenario


def __getattr__(name: str) -> Any:
    """Import a public function on first access (PEP 562)."""
    where = _PUBLIC.get(name)
    if where is None:
        raise AttributeError(f"module 'atm_dnf' has no attribute {name!r}")
    module, attribute = where
    return getattr(importlib.import_module(module), attribute)


def __dir__() -> list[str]:
    """Module attributes plus the lazily imported public names."""
    return sorted([*globals(), *_PUBLIC])
