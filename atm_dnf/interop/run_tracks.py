"""A run folder -> geodetic tracks, goals and loss-of-separation intervals (for KML and CZML).

:func:`read_run` is the one place in this package that reads a run folder:
it takes ``states.csv`` and the resolved ``scenario.toml`` and nothing else.
Positions are converted with the scenario's own geodetic origin
(``atm_dnf.geodesy.LocalFrame``); a scenario that does not set one has the
scenario model's default origin (37.62 N, 122.38 W, 3000 m), and the files
say so. Times are seconds of the run, placed on a fixed epoch
(:data:`EPOCH`, stated in the files): a run has no calendar time.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from atm_dnf.errors import InputError
from atm_dnf.geodesy import FloatArray, LocalFrame
from atm_dnf.run.summary import pair_distances
from atm_dnf.scenario.model import Scenario, World

EPOCH = "2000-01-01T00:00:00Z"
"""Calendar time given to t = 0 of a run in KML and CZML files."""


@dataclass(frozen=True)
class Track:
    """One aircraft's logged positions while it was active.

    Attributes
    ----------
    agent : str
    t_s : ndarray, shape (K,)
        Times [s] since the start of the run.
    lat_deg, lon_deg, alt_m : ndarray, shape (K,)
        Geodetic position; altitude above the origin's datum (MSL) [m].
    """

    agent: str
    t_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray


@dataclass(frozen=True)
class Goal:
    """One aircraft's goal: geodetic position [deg, deg, m]."""

    agent: str
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class LossOfSeparation:
    """An interval in which a pair was closer than its clearance (sum of protected radii).

    Attributes
    ----------
    agent_a, agent_b : str
    t_start_s, t_end_s : float
        First and last logged time inside the clearance [s].
    min_distance_m, clearance_m : float
        Closest centre distance in the interval and the clearance [m].
    """

    agent_a: str
    agent_b: str
    t_start_s: float
    t_end_s: float
    min_distance_m: float
    clearance_m: float


@dataclass(frozen=True)
class RunTracks:
    """What KML and CZML show of one run."""

    name: str
    world: World
    default_origin: bool
    tracks: tuple[Track, ...]
    goals: tuple[Goal, ...]
    losses: tuple[LossOfSeparation, ...]

    def origin_text(self) -> str:
        """One sentence naming the geodetic origin and where it came from."""
        w = self.world
        where = "the scenario model's default origin" if self.default_origin else "the scenario's"
        return (
            f"Geodetic origin {w.origin_lat_deg}, {w.origin_lon_deg}, {w.origin_alt_m} m "
            f"({where}); t = 0 of the run is {EPOCH}."
        )


def read_run(path: str | Path) -> tuple[Scenario, pd.DataFrame]:
    """The resolved scenario and ``states.csv`` of a run folder.

    The only reader of run folders here (repoint it when the project's reader
    changes).

    Raises
    ------
    InputError
        One line if the folder lacks ``scenario.toml`` or ``states.csv``.
    """
    from atm_dnf.run.reader import read_run_folder
    from atm_dnf.scenario.loader import load_scenario

    folder = Path(path)
    for name in ("scenario.toml", "states.csv", "manifest.json"):
        if not (folder / name).is_file():
            raise InputError(
                [f"{folder}: expected a run folder (atm-dnf run --out DIR), got no {name}"]
            )
    run = read_run_folder(folder)
    return load_scenario(folder / "scenario.toml"), run.states


def run_tracks(scenario: Scenario, states: pd.DataFrame) -> RunTracks:
    """Tracks, goals and losses of separation of a run (``states.csv`` rows, time-major)."""
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    defaults = {f.name: f.default for f in fields(World) if f.name != "radius_m"}
    default_origin = all(getattr(w, k) == v for k, v in defaults.items())
    ids = [a.id for a in scenario.agents]
    times = np.sort(states["t_s"].unique())
    t_count, n = len(times), len(ids)
    ordered = states.set_index(["t_s", "agent"]).reindex(
        pd.MultiIndex.from_product([times, ids], names=["t_s", "agent"])
    )
    position = ordered[["x_m", "y_m", "z_m"]].to_numpy(dtype=float).reshape(t_count, n, 3)
    active = ordered["active"].eq(True).to_numpy(dtype=bool).reshape(t_count, n)
    tracks = []
    for i, agent in enumerate(ids):
        rows = active[:, i] & np.all(np.isfinite(position[:, i]), axis=1)
        lat, lon, alt = frame.ned_to_geodetic(position[rows, i])
        tracks.append(Track(agent, times[rows], lat, lon, alt))
    goals = []
    for spec in scenario.agents:
        glat, glon, galt = (float(v) for v in frame.ned_to_geodetic(spec.goal_m))
        goals.append(Goal(spec.id, glat, glon, galt))
    return RunTracks(
        name=scenario.name,
        world=w,
        default_origin=default_origin,
        tracks=tuple(tracks),
        goals=tuple(goals),
        losses=tuple(_losses(scenario, times, position, active)),
    )


def _losses(
    scenario: Scenario, times: FloatArray, position: FloatArray, active: np.ndarray
) -> list[LossOfSeparation]:
    """Every maximal run of logged samples with a pair inside its clearance."""
    ids = [a.id for a in scenario.agents]
    radius = np.array([a.radius_m for a in scenario.agents], dtype=float)
    out: list[LossOfSeparation] = []
    if len(times) == 0 or len(ids) < 2:
        return out
    pairs, dist = pair_distances(np.nan_to_num(position, nan=0.0))
    for p, (a, b) in enumerate(pairs):
        clearance = float(radius[a] + radius[b])
        inside = (dist[:, p] < clearance) & active[:, a] & active[:, b]
        edges = np.diff(np.concatenate([[0], inside.astype(np.int8), [0]]))
        for start, stop in zip(
            np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True
        ):
            out.append(
                LossOfSeparation(
                    ids[a],
                    ids[b],
                    float(times[start]),
                    float(times[stop - 1]),
                    float(dist[start:stop, p].min()),
                    clearance,
                )
            )
    return out
