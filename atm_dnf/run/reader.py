"""The one reader of a run folder (``docs/contracts.md``): the manifest and the four tables.

:mod:`atm_dnf.run.folder` writes a run folder; this module reads it back, and every part of
:mod:`analysis` reads run folders through it. It imports only json, numpy, pandas and the
standard library, so reading a run folder never loads the simulator (no flight models,
surveillance, JSBSim or pymavlink).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

MANIFEST = "manifest.json"
BATCH_RECORD = "batch_run.json"
TABLES = ("states", "summary", "pairs", "events")
"""The CSV files of a run folder, ``<name>.csv``."""

_DTYPES: dict[str, dict[str, type]] = {
    "states": {"agent": str},
    "summary": {"agent": str},
    "pairs": {"agent_a": str, "agent_b": str},
    "events": {"agent": str},
}


@dataclass(frozen=True)
class RunFolder:
    """A run folder read back.

    Attributes
    ----------
    path : Path
    manifest : dict
        ``manifest.json`` ({} when the folder has none, e.g. a partial run).
    states, summary, pairs, events : DataFrame
        The CSV files (an empty frame for a file the folder lacks).
    """

    path: Path
    manifest: dict[str, Any]
    states: pd.DataFrame
    summary: pd.DataFrame
    pairs: pd.DataFrame
    events: pd.DataFrame

    def scenario_table(self) -> Mapping[str, Any]:
        """The resolved scenario as a table: from the manifest, else ``scenario.toml``."""
        scenario = self.manifest.get("scenario")
        if isinstance(scenario, Mapping):
            return scenario
        path = self.path / "scenario.toml"
        if path.is_file():
            return tomllib.loads(path.read_text(encoding="utf-8"))
        return {}

    def agent_tables(self) -> list[Mapping[str, Any]]:
        """The ``[[agents]]`` tables of the resolved scenario, in index order."""
        agents = self.scenario_table().get("agents", ()) or ()
        return [a for a in agents if isinstance(a, Mapping) and "id" in a]

    def goals_m(self) -> dict[str, tuple[float, float, float]]:
        """Agent id -> goal (NED [m]) ({} if the folder has no scenario)."""
        return {
            str(a["id"]): (float(a["goal_m"][0]), float(a["goal_m"][1]), float(a["goal_m"][2]))
            for a in self.agent_tables()
            if "goal_m" in a
        }

    def radii_m(self) -> dict[str, float]:
        """Agent id -> protected radius [m]."""
        return {str(a["id"]): float(a["radius_m"]) for a in self.agent_tables() if "radius_m" in a}

    def world_radius_m(self) -> float | None:
        """The workspace radius [m], None if unbounded or unknown."""
        world = self.scenario_table().get("world", {})
        radius = world.get("radius_m") if isinstance(world, Mapping) else None
        return float(radius) if isinstance(radius, int | float) and math.isfinite(radius) else None

    def clearances_m(self) -> dict[tuple[str, str], float]:
        """Clearance r_a + r_b [m] per pair: from ``pairs.csv``, else from the scenario."""
        if "clearance_m" in self.pairs.columns:
            return {
                (str(a), str(b)): float(c)
                for a, b, c in zip(
                    self.pairs["agent_a"],
                    self.pairs["agent_b"],
                    self.pairs["clearance_m"],
                    strict=True,
                )
            }
        radii = self.radii_m()
        return {(a, b): radii[a] + radii[b] for a, b in itertools.combinations(radii, 2)}

    @property
    def name(self) -> str:
        """The scenario name (the folder's name if the folder has no scenario)."""
        return str(self.scenario_table().get("name", self.path.name))


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    data = json.loads(path.read_text(encoding="utf-8"))
    return data if isinstance(data, dict) else {}


def read_table(path: str | Path, table: str) -> pd.DataFrame:
    """One CSV of a run folder (``table`` in :data:`TABLES`); empty if the file is missing."""
    file = Path(path) / f"{table}.csv"
    if not file.is_file():
        return pd.DataFrame()
    return pd.read_csv(file, dtype=_DTYPES[table], keep_default_na=table != "events")


def read_manifest(path: str | Path) -> dict[str, Any]:
    """``manifest.json`` of a run folder ({} if it has none)."""
    return _read_json(Path(path) / MANIFEST)


def is_complete(path: str | Path) -> bool:
    """Whether the run folder is complete (the writer puts the manifest last)."""
    return (Path(path) / MANIFEST).is_file()


def read_batch_record(path: str | Path) -> dict[str, Any]:
    """``batch_run.json`` the batch engine left in a run folder ({} if none or unreadable)."""
    try:
        return _read_json(Path(path) / BATCH_RECORD)
    except (OSError, ValueError):
        return {}


def read_run_folder(path: str | Path) -> RunFolder:
    """Read a run folder written by :func:`atm_dnf.run.folder.write_run_folder`.

    Parameters
    ----------
    path : path
        The folder. ``states.csv`` must exist; any other file may be missing
        (an empty manifest or frame stands in for it).

    Raises
    ------
    FileNotFoundError
        If the folder has no ``states.csv``.
    """
    p = Path(path)
    if not (p / "states.csv").is_file():
        raise FileNotFoundError(f"{p}: not a run folder (no states.csv)")
    return RunFolder(p, read_manifest(p), *(read_table(p, t) for t in TABLES))
