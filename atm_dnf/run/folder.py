"""The run folder's one writer: the files of ``docs/contracts.md`` written from a RunResult.

| file | one row per |
|---|---|
| ``manifest.json`` | run: resolved scenario, model, seed, versions, wall time, status |
| ``scenario.toml`` | the resolved scenario as a runnable file |
| ``states.csv`` | (time, agent) |
| ``summary.csv`` | agent |
| ``pairs.csv`` | pair of agents |
| ``separation.csv`` | (time, pair): pairwise centre distance (large fleets: near pairs) |
| ``events.csv`` | event |
| ``monitors.csv`` | run: monitors of the theory's assumptions (:mod:`atm_dnf.run.monitors`) |
| ``traffic.tlog`` | MAVLink packet (MAVLink surveillance only) |

The one reader is :mod:`atm_dnf.run.reader` (light: it never imports the
simulator). Plots are made from these files by :mod:`analysis.plots` (the
CLI's job), so the run folder alone is enough to reproduce every figure.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from atm_dnf._version import __version__
from atm_dnf.geodesy import LocalFrame
from atm_dnf.run.monitors import livelock_events, with_monitor_columns, write_monitors
from atm_dnf.run.reader import RunFolder
from atm_dnf.run.simulation import RunResult
from atm_dnf.run.summary import (
    arrival_tolerances,
    distances_of_pairs,
    near_pair_samples,
    pair_distances,
    separation_events,
    summarise_agents,
    summarise_pairs,
)
from atm_dnf.scenario.writer import scenario_to_toml

STATE_COLUMNS = [
    "t_s", "agent", "x_m", "y_m", "z_m", "bank_rad", "elevation_rad", "azimuth_rad",
    "u_mps", "omega_bank_radps", "omega_elevation_radps", "omega_azimuth_radps", "phi",
    "speed_mps", "active", "saturated", "guard_active", "lyapunov",
]  # fmt: skip
FEEDFORWARD_COLUMNS = [
    "omega_feedforward_bank_radps", "omega_feedforward_elevation_radps",
    "omega_feedforward_azimuth_radps",
]  # fmt: skip
"""The feed-forward part of each omega command (the DNF's d/dt phi_hat; 0 for the
baselines); the feedback part is ``omega_* - omega_feedforward_*``. After the geodetic
columns."""
GEODETIC_COLUMNS = ["lat_deg", "lon_deg", "alt_m"]
"""Geodetic position of each state row (WGS-84; ``alt_m`` above the datum of
``world.origin_alt_m``), after the columns above and before the flight-model diagnostics."""

SEPARATION_COLUMNS = ["t_s", "agent_a", "agent_b", "distance_m", "distance_over_clearance"]
SEPARATION_ALL_PAIRS_MAX_AGENTS = 16
"""Up to this many agents ``separation.csv`` holds every pair."""
SEPARATION_NEAR_CLEARANCES = 10.0
"""Beyond :data:`SEPARATION_ALL_PAIRS_MAX_AGENTS` agents, only the pairs whose minimum
distance came within this many clearances (r_a + r_b)."""

PAIRS_RENAMED = {"min_distance_m": "min_separation_m"}
"""``pairs.csv`` calls the minimum centre distance what ``summary.csv`` calls it."""


def geodetic_columns(result: RunResult) -> dict[str, np.ndarray]:
    """``lat_deg, lon_deg, alt_m`` of every state row (time-major), from the scenario's
    geodetic origin (``world.origin_*``; every scenario has one, see
    :class:`atm_dnf.scenario.model.World`)."""
    w = result.scenario.world
    if result.position_m.size == 0:
        return {name: np.empty(0) for name in GEODETIC_COLUMNS}
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    lat, lon, alt = frame.ned_to_geodetic(result.position_m.reshape(-1, 3))
    return {"lat_deg": lat, "lon_deg": lon, "alt_m": alt}


def _near_pair_distances(result: RunResult, radius_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs that came within :data:`SEPARATION_NEAR_CLEARANCES` clearances while both
    were active, in :func:`pair_distances`' order, and their distances at every sample.

    The same pairs and bits as :func:`pair_distances` filtered by each pair's minimum, without
    its (T, N (N - 1) / 2) tables (25 GB at 10,000 aircraft and 21 samples).

    Returns
    -------
    pairs : ndarray of int, shape (P, 2); distance_m : ndarray, shape (T, P)
    """
    near = near_pair_samples(result.position_m, result.active, radius_m, SEPARATION_NEAR_CLEARANCES)
    n = result.position_m.shape[1]
    key = np.unique(near.a.astype(np.int64) * n + near.b)  # (a, b) in lexicographic order
    pairs = np.stack([key // n, key % n], axis=1).astype(np.intp)
    return pairs, distances_of_pairs(result.position_m, pairs[:, 0], pairs[:, 1])


def separation_frame(result: RunResult) -> pd.DataFrame:
    """``separation.csv``: the centre distance of each pair at each log sample where both are
    active, long format, time-major; its minimum per pair is ``pairs.csv``'s
    ``min_separation_m`` (same samples, same arithmetic).

    Pairs: all of them up to :data:`SEPARATION_ALL_PAIRS_MAX_AGENTS` agents, else those whose
    minimum came within :data:`SEPARATION_NEAR_CLEARANCES` clearances.
    """
    sc = result.scenario
    n = sc.n_agents
    if n < 2 or len(result.t_s) == 0:
        return pd.DataFrame(columns=SEPARATION_COLUMNS)
    radius = np.array([a.radius_m for a in sc.agents], dtype=float)
    if n <= SEPARATION_ALL_PAIRS_MAX_AGENTS:
        pairs, dist = pair_distances(result.position_m)  # (P, 2), (T, P)
    else:  # the pairs that came near (k-d tree per sample), then their distance at every sample
        pairs, dist = _near_pair_distances(result, radius)
    clearance = radius[pairs[:, 0]] + radius[pairs[:, 1]]
    both = result.active[:, pairs[:, 0]] & result.active[:, pairs[:, 1]]
    k, p = np.nonzero(both)
    ids = np.array(result.agent_ids, dtype=object)
    return pd.DataFrame(
        {
            "t_s": result.t_s[k],
            "agent_a": ids[pairs[p, 0]],
            "agent_b": ids[pairs[p, 1]],
            "distance_m": dist[k, p],
            "distance_over_clearance": dist[k, p] / clearance[p],
        },
        columns=SEPARATION_COLUMNS,
    )


def states_frame(result: RunResult) -> pd.DataFrame:
    """``states.csv`` as a DataFrame: T x N rows, time-major."""
    t_count, n = result.speed_mps.shape if result.speed_mps.size else (0, result.scenario.n_agents)
    ids = np.array(result.agent_ids, dtype=object)
    rep = lambda a: np.repeat(a, n)  # noqa: E731
    flat = lambda a: a.reshape(t_count * n, *a.shape[2:])  # noqa: E731
    pos, ori, om = flat(result.position_m), flat(result.orientation_rad), flat(result.omega_radps)
    df = pd.DataFrame(
        {
            "t_s": rep(result.t_s),
            "agent": np.tile(ids, t_count),
            "x_m": pos[:, 0] if t_count else [],
            "y_m": pos[:, 1] if t_count else [],
            "z_m": pos[:, 2] if t_count else [],
            "bank_rad": ori[:, 0] if t_count else [],
            "elevation_rad": ori[:, 1] if t_count else [],
            "azimuth_rad": ori[:, 2] if t_count else [],
            "u_mps": flat(result.u_mps),
            "omega_bank_radps": om[:, 0] if t_count else [],
            "omega_elevation_radps": om[:, 1] if t_count else [],
            "omega_azimuth_radps": om[:, 2] if t_count else [],
            "phi": flat(result.phi),
            "speed_mps": flat(result.speed_mps),
            "active": flat(result.active),
            "saturated": flat(result.saturated),
            "guard_active": flat(result.guard_active),
            "lyapunov": rep(result.lyapunov),
        },
        columns=STATE_COLUMNS,
    )
    for name, values in geodetic_columns(result).items():
        df[name] = values
    if result.omega_feedforward_radps is not None and t_count:
        ff = flat(result.omega_feedforward_radps)
        for c, name in enumerate(FEEDFORWARD_COLUMNS):
            df[name] = ff[:, c]
    # Flight-model diagnostics (JSBSim: autopilot references, flown commands) as extra columns.
    for name, values in result.model_diagnostics.items():
        df[name] = flat(values[:t_count])
    return df


def summary_frame(result: RunResult) -> pd.DataFrame:
    """``summary.csv``: one row per agent, with message statistics when MAVLink ran."""
    tol = arrival_tolerances(result.scenario, result.capture_radius_m)
    df = summarise_agents(
        result.scenario,
        result.t_s,
        result.position_m,
        result.orientation_rad,
        result.active,
        result.saturated,
        result.guard_activations,
        result.captured_at_s,
        tol,
    )
    if result.link_stats:
        df["msgs_sent"] = [s.sent for s in result.link_stats]
        df["msgs_delivered"] = [s.delivered for s in result.link_stats]
        df["msgs_dropped"] = [s.dropped for s in result.link_stats]
        df["msgs_rejected"] = [s.rejected for s in result.link_stats]
        df["mean_track_age_s"] = [s.mean_track_age_s for s in result.link_stats]
    df = with_monitor_columns(df, result)  # issue 11: monitors of the theory's assumptions
    return df


def events_frame(result: RunResult) -> pd.DataFrame:
    """``events.csv``: run events plus losses of clearance and workspace exits, by time."""
    rows = [(e.t_s, e.agent, e.kind, e.detail) for e in result.events]
    rows += separation_events(result.scenario, result.t_s, result.position_m, result.active)
    rows += livelock_events(result)  # issue 11: monitors
    if result.status != "ok" and not any(r[2] == "run_failed" for r in rows):
        rows.append(
            (float(result.t_s[-1]) if len(result.t_s) else 0.0, "", "run_failed", result.reason)
        )
    df = pd.DataFrame(rows, columns=["t_s", "agent", "kind", "detail"])
    return df.sort_values("t_s", kind="stable").reset_index(drop=True)


def package_versions() -> dict[str, str]:
    """Versions of the packages that shape a run's numbers (a new dict each call)."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple[tuple[str, str], ...]:
    """The versions, looked up once per process (5.7 ms a lookup, measured)."""
    versions = {"atm_dnf": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "pandas", "jsbsim", "pymavlink", "matplotlib"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return tuple(versions.items())


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def manifest(result: RunResult) -> dict[str, Any]:
    """``manifest.json`` contents."""
    sc = result.scenario
    return {
        "schema_version": 1,
        "scenario_name": sc.name,
        "scenario_source": str(sc.source) if sc.source is not None else None,
        "model": sc.simulation.model,
        "speed_policy": sc.simulation.speed_policy,
        "surveillance": sc.surveillance.kind,
        "seed": sc.simulation.seed,
        "status": result.status,
        "reason": result.reason,
        "wall_time_s": result.wall_time_s,
        "simulated_time_s": float(result.t_s[-1]) if len(result.t_s) else 0.0,
        "guard_activations": int(np.sum(result.guard_activations)),
        "surveillance_details": _jsonable(result.surveillance_details),
        "versions": package_versions(),
        "scenario": _jsonable(sc),
    }


_QUOTE_CHARS = frozenset(',"\r\n')
"""What makes the csv module (pandas' writer) quote a field."""


def _plain_cells(column: pd.Series) -> list[str] | None:
    """The cells ``DataFrame.to_csv`` writes for a column, or None if not a plain column.

    Plain: float64 (``repr``, which is numpy's ``astype(str)`` shortest round-trip text, and
    '' for NaN), integers (``str``), bool (``True`` / ``False``), or strings that need no
    quoting (None and NaN as '').
    """
    values = column.to_numpy()
    kind = values.dtype.kind
    if kind == "f" and values.dtype.itemsize == 8:
        cells = list(map(repr, values.tolist()))
        for i in np.flatnonzero(np.isnan(values)).tolist():
            cells[i] = ""
        return cells
    if kind in "iu":
        return list(map(str, values.tolist()))
    if kind == "b":
        return ["True" if v else "False" for v in values.tolist()]
    if kind != "O":
        return None
    cells = []
    for v in values.tolist():
        if v is None or (isinstance(v, float) and math.isnan(v)):
            cells.append("")
        elif isinstance(v, str) and _QUOTE_CHARS.isdisjoint(v):
            cells.append(v)
        else:
            return None
    return cells


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """``frame.to_csv(path, index=False)``, byte for byte, about twice as fast on plain columns.

    Frames of two or more plain columns (:func:`_plain_cells`) with plain string labels
    are joined here; any other frame goes to pandas. Byte-identical to pandas on every
    file of the shipped scenarios' run folders and on edge values (tested).
    """
    labels = list(frame.columns)
    plain = len(labels) >= 2 and all(
        isinstance(c, str) and c and _QUOTE_CHARS.isdisjoint(c) for c in labels
    )
    columns = [_plain_cells(frame[c]) for c in labels] if plain else []
    if not plain or any(c is None for c in columns):
        frame.to_csv(path, index=False)
        return
    end = os.linesep
    lines = [",".join(labels), *map(",".join, zip(*columns, strict=True))]
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(end.join(lines) + end)


def write_run_folder(result: RunResult, out_dir: str | Path) -> Path:
    """Write every file of the run folder (not the plots) and return its path.

    Works for failed runs too: whatever was logged is written, and the manifest
    and ``events.csv`` say why the run stopped.
    """
    return write_run_tables(result, out_dir).path


def write_run_tables(result: RunResult, out_dir: str | Path) -> RunFolder:
    """:func:`write_run_folder`, returning what it wrote as the reader would read it back.

    The returned :class:`~atm_dnf.run.reader.RunFolder` holds the written frames
    (``states``, ``summary``, ``pairs``, ``events``) and the manifest parsed from the
    written JSON text, so metrics computed from it need no re-reading of the files
    (the batch job's metrics; equal to those of the folder read back, tested).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)  # the caller owns it (atm_dnf.outputs)
    states = states_frame(result)
    write_csv(states, out / "states.csv")
    summary = summary_frame(result)
    write_csv(summary, out / "summary.csv")
    pairs = summarise_pairs(result.scenario, result.t_s, result.position_m, result.active)
    pairs = pairs.rename(columns=PAIRS_RENAMED)
    write_csv(pairs, out / "pairs.csv")
    write_csv(separation_frame(result), out / "separation.csv")
    events = events_frame(result)
    write_csv(events, out / "events.csv")
    write_monitors(result, out)  # issue 11: monitors.csv
    (out / "scenario.toml").write_text(scenario_to_toml(result.scenario), encoding="utf-8")
    if result.tlog is not None:
        (out / "traffic.tlog").write_bytes(result.tlog)
    # The manifest goes last: its presence marks a complete folder.
    text = json.dumps(manifest(result), indent=2)
    (out / "manifest.json").write_text(text, encoding="utf-8")
    return RunFolder(out, json.loads(text), states, summary, pairs, events)
