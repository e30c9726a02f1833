"""Kinematic vs 6-DOF comparison: ``tracking.csv`` and overlay figures, from run folders only.

Pipeline position: ``DIR/kinematic``, ``DIR/jsbsim`` (and optionally
``DIR/jsbsim_open_loop``) run folders ``--analysis--> DIR/tracking.csv, DIR/plots/``.
``atm-dnf compare`` writes the folders and calls :func:`write_comparison`.

``tracking.csv`` has one row per agent:

========================================= ===============================================
column                                    meaning
========================================= ===============================================
``rms_deviation_m``, ``max_deviation_m``, 3D distance between the agent's positions in the
``final_deviation_m``                     two models at the same log times, while it is
                                          active in both (closed loop: the same planner
                                          replanning on each model's own states)
``speed_tracking_rms_mps``                RMS of JSBSim airspeed minus the autopilot's speed
                                          reference (the command after the envelope's
                                          speed range and acceleration limit)
``elevation_tracking_rms_rad``,           RMS of the flight-path angle / course minus the
``azimuth_tracking_rms_rad``              autopilot's references (the commanded rates,
                                          clipped to the envelope, integrated)
``elevation_rate_tracking_rms_radps``,    RMS of the achieved rates (forward differences of
``azimuth_rate_tracking_rms_radps``       the logged angles) minus the commanded rates the
                                          aircraft flew (after the envelope clip); with the
                                          planner closing the loop this is the fairer
                                          measure, since a reference turning at the rate
                                          limit keeps a constant angle lag
``speed_command_rms_mps``                 RMS of airspeed minus the planner's raw ``u``
``saturated_fraction_kinematic``,         fraction of the agent's active log samples in
``saturated_fraction_jsbsim``             which any envelope limit clipped its command
``min_separation_kinematic_m``, ...       from each run's ``summary.csv``
``arrived_*``, ``arrival_time_*_s``       capture (flyable policy) in each run
``open_loop_rms_drift_m``, ...            with an open-loop run: distance between the
                                          JSBSim aircraft flying the kinematic run's
                                          recorded commands and the kinematic path; this
                                          isolates the autopilot's tracking error from the
                                          effect of replanning on the 6-DOF states
========================================= ===============================================

Everything here reads files; nothing imports the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from analysis.metrics import model_deviation
from atm_dnf.run.reader import RunFolder, is_complete, read_run_folder

KINEMATIC, JSBSIM, OPEN_LOOP = "kinematic", "jsbsim", "jsbsim_open_loop"

TRACKING_COLUMNS = [
    "agent",
    "rms_deviation_m",
    "max_deviation_m",
    "final_deviation_m",
    "speed_tracking_rms_mps",
    "elevation_tracking_rms_rad",
    "azimuth_tracking_rms_rad",
    "elevation_rate_tracking_rms_radps",
    "azimuth_rate_tracking_rms_radps",
    "speed_command_rms_mps",
    "saturated_fraction_kinematic",
    "saturated_fraction_jsbsim",
    "min_separation_kinematic_m",
    "min_separation_jsbsim_m",
    "arrived_kinematic",
    "arrived_jsbsim",
    "arrival_time_kinematic_s",
    "arrival_time_jsbsim_s",
]
OPEN_LOOP_COLUMNS = [
    "open_loop_rms_drift_m",
    "open_loop_max_drift_m",
    "open_loop_final_drift_m",
    "open_loop_speed_tracking_rms_mps",
    "open_loop_elevation_tracking_rms_rad",
    "open_loop_azimuth_tracking_rms_rad",
]


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def _active(g: pd.DataFrame) -> pd.DataFrame:
    return g[g["active"].astype(bool)] if "active" in g else g


def autopilot_tracking(states: pd.DataFrame) -> pd.DataFrame:
    """Per agent RMS of achieved minus reference speed, flight-path angle and course.

    Parameters
    ----------
    states : DataFrame
        ``states.csv`` of a JSBSim run (with the ``ref_*`` diagnostic columns;
        without them the errors are NaN).

    Returns
    -------
    DataFrame
        ``agent, speed_tracking_rms_mps, elevation_tracking_rms_rad,
        azimuth_tracking_rms_rad, elevation_rate_tracking_rms_radps,
        azimuth_rate_tracking_rms_radps, speed_command_rms_mps``.
    """
    rows = []
    has_ref = {"ref_speed_mps", "ref_elevation_rad", "ref_azimuth_rad"} <= set(states.columns)
    flown = {"flown_omega_elevation_radps", "flown_omega_azimuth_radps"} <= set(states.columns)
    for agent, g in states.groupby(states["agent"].astype(str), sort=False):
        g = _active(g).sort_values("t_s", kind="stable")
        speed = g["speed_mps"].to_numpy(dtype=float)
        rate_cols = (
            ("flown_omega_elevation_radps", "flown_omega_azimuth_radps")
            if flown
            else ("omega_elevation_radps", "omega_azimuth_radps")
        )
        t = g["t_s"].to_numpy(dtype=float)
        dt = np.diff(t)
        el = g["elevation_rad"].to_numpy(dtype=float)
        az = np.unwrap(g["azimuth_rad"].to_numpy(dtype=float))
        rate_err = {}
        for name, angle, col in (("elevation", el, rate_cols[0]), ("azimuth", az, rate_cols[1])):
            cmd = g[col].to_numpy(dtype=float)[:-1]
            achieved = np.diff(angle) / np.where(dt > 0, dt, np.nan)
            rate_err[name] = _rms(achieved - cmd)
        row = {
            "agent": agent,
            "elevation_rate_tracking_rms_radps": rate_err["elevation"],
            "azimuth_rate_tracking_rms_radps": rate_err["azimuth"],
            "speed_command_rms_mps": _rms(speed - g["u_mps"].to_numpy(dtype=float)),
        }
        if has_ref:
            row["speed_tracking_rms_mps"] = _rms(speed - g["ref_speed_mps"].to_numpy(dtype=float))
            d_el = g["elevation_rad"].to_numpy(dtype=float) - g["ref_elevation_rad"].to_numpy(
                dtype=float
            )
            d_az = _wrap(
                g["azimuth_rad"].to_numpy(dtype=float) - g["ref_azimuth_rad"].to_numpy(dtype=float)
            )
            row["elevation_tracking_rms_rad"] = _rms(d_el)
            row["azimuth_tracking_rms_rad"] = _rms(d_az)
        else:
            row.update(
                speed_tracking_rms_mps=np.nan,
                elevation_tracking_rms_rad=np.nan,
                azimuth_tracking_rms_rad=np.nan,
            )
        rows.append(row)
    return pd.DataFrame(
        rows,
        columns=[
            "agent",
            "speed_tracking_rms_mps",
            "elevation_tracking_rms_rad",
            "azimuth_tracking_rms_rad",
            "elevation_rate_tracking_rms_radps",
            "azimuth_rate_tracking_rms_radps",
            "speed_command_rms_mps",
        ],
    )


def saturated_fraction(states: pd.DataFrame) -> dict[str, float]:
    """Per agent: fraction of active log samples with any envelope limit clipping."""
    out = {}
    for agent, g in states.groupby(states["agent"].astype(str), sort=False):
        g = _active(g)
        out[agent] = float(g["saturated"].astype(bool).mean()) if len(g) else float("nan")
    return out


def deviation_series(states_a: pd.DataFrame, states_b: pd.DataFrame) -> pd.DataFrame:
    """``t_s, agent, deviation_m``: 3D distance between the runs at common log times
    while the agent is active in both."""
    cols = ["t_s", "agent", "x_m", "y_m", "z_m", "active"]
    a, b = states_a[cols].copy(), states_b[cols].copy()
    for df in (a, b):
        df["t_key"] = np.round(df["t_s"].to_numpy(dtype=float), 9)
        df["agent"] = df["agent"].astype(str)
    m = a.merge(b, on=["t_key", "agent"], suffixes=("_a", "_b"))
    m = m[m["active_a"].astype(bool) & m["active_b"].astype(bool)]
    diff = m[["x_m_a", "y_m_a", "z_m_a"]].to_numpy() - m[["x_m_b", "y_m_b", "z_m_b"]].to_numpy()
    return pd.DataFrame(
        {
            "t_s": m["t_s_a"].to_numpy(),
            "agent": m["agent"].to_numpy(),
            "deviation_m": np.linalg.norm(diff, axis=1),
        }
    ).sort_values(["agent", "t_s"], kind="stable")


def tracking_table(
    kinematic: RunFolder, jsbsim: RunFolder, open_loop: RunFolder | None = None
) -> pd.DataFrame:
    """The rows of ``tracking.csv`` (see the module docstring), one per agent."""
    agents = [str(a) for a in kinematic.summary["agent"]]
    table = pd.DataFrame({"agent": agents})
    dev = model_deviation(kinematic.states, jsbsim.states)
    table = table.merge(dev.astype({"agent": str}), on="agent", how="left")
    table = table.merge(autopilot_tracking(jsbsim.states), on="agent", how="left")
    for label, run in ((KINEMATIC, kinematic), (JSBSIM, jsbsim)):
        sat = saturated_fraction(run.states)
        table[f"saturated_fraction_{label}"] = [sat.get(a, np.nan) for a in agents]
        summary = run.summary.assign(agent=run.summary["agent"].astype(str)).set_index("agent")
        table[f"min_separation_{label}_m"] = [
            summary["min_separation_m"].get(a, np.nan) for a in agents
        ]
        table[f"arrived_{label}"] = [bool(summary["arrived"].get(a, False)) for a in agents]
        table[f"arrival_time_{label}_s"] = [
            summary["arrival_time_s"].get(a, np.nan) for a in agents
        ]
    columns = list(TRACKING_COLUMNS)
    if open_loop is not None:
        drift = model_deviation(kinematic.states, open_loop.states).astype({"agent": str})
        drift = drift.rename(
            columns={
                "rms_deviation_m": "open_loop_rms_drift_m",
                "max_deviation_m": "open_loop_max_drift_m",
                "final_deviation_m": "open_loop_final_drift_m",
            }
        )
        table = table.merge(drift, on="agent", how="left")
        ol = autopilot_tracking(open_loop.states).rename(
            columns={
                "speed_tracking_rms_mps": "open_loop_speed_tracking_rms_mps",
                "elevation_tracking_rms_rad": "open_loop_elevation_tracking_rms_rad",
                "azimuth_tracking_rms_rad": "open_loop_azimuth_tracking_rms_rad",
            }
        )
        ol = ol[["agent", *(c for c in ol.columns if c.startswith("open_loop_"))]]
        table = table.merge(ol, on="agent", how="left")
        columns += OPEN_LOOP_COLUMNS
    return table[columns]


# --- figures ------------------------------------------------------------------------------


def _colours(n: int) -> list[Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


STYLES = {
    KINEMATIC: ("-", "kinematic (eq. 1)"),
    JSBSIM: ("--", "JSBSim 6-DOF, closed loop"),
    OPEN_LOOP: (":", "JSBSim, open-loop replay"),
}


def plot_trajectory_overlay(
    runs: Mapping[str, pd.DataFrame],
    goals: Mapping[str, tuple[float, float, float]],
    path: Path,
    *,
    origin_alt_m: float | None = None,
    dpi: int = 100,
) -> Path:
    """Top view and altitude-over-time of every agent in every run, overlaid.

    The altitude axis is ``-z``, height above the NED origin [m]; ``origin_alt_m`` (the
    scenario's ``world.origin_alt_m``, MSL) is named on the axis when given.
    """
    fig = Figure(figsize=(14.0, 6.0), layout="constrained")
    ax_top, ax_alt = fig.subplots(1, 2, width_ratios=(1.0, 1.2))
    first = next(iter(runs.values()))
    agents = [str(a) for a in pd.unique(first["agent"])]
    colours = dict(zip(agents, _colours(len(agents)), strict=True))
    for label, states in runs.items():
        ls, _ = STYLES[label]
        for agent, g in states.groupby(states["agent"].astype(str), sort=False):
            g = g.sort_values("t_s")
            c = colours.get(agent, "k")
            ax_top.plot(g["y_m"], g["x_m"], ls=ls, color=c, lw=1.4)
            ax_alt.plot(g["t_s"], -g["z_m"], ls=ls, color=c, lw=1.4)
    for agent, goal in goals.items():
        if agent in colours:
            ax_top.plot(goal[1], goal[0], "*", color=colours[agent], ms=13, mec="k", mew=0.6)
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("east y [m]")
    ax_top.set_ylabel("north x [m]")
    ax_top.set_title("top view (north up)")
    ax_alt.set_xlabel("t [s]")
    origin = f", origin at {origin_alt_m:g} m MSL" if origin_alt_m is not None else ""
    ax_alt.set_ylabel(f"height above the origin -z [m]{origin}")
    ax_alt.set_title("altitude relative to the NED origin")
    for ax in (ax_top, ax_alt):
        ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color=colours[a], lw=2, label=a) for a in agents]
    handles += [Line2D([], [], color="0.3", ls=STYLES[k][0], label=STYLES[k][1]) for k in runs]
    ax_alt.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)
    fig.suptitle("Same planner, kinematic model vs JSBSim 6-DOF")
    return _save(fig, path, dpi)


def plot_deviation(series: Mapping[str, pd.DataFrame], path: Path, *, dpi: int = 100) -> Path:
    """Deviation from the kinematic path over time, per agent (closed loop, open loop)."""
    fig = Figure(figsize=(10.0, 5.6), layout="constrained")
    ax = fig.subplots()
    agents: list[str] = []
    for df in series.values():
        agents += [a for a in pd.unique(df["agent"].astype(str)) if a not in agents]
    colours = dict(zip(agents, _colours(len(agents)), strict=True))
    for label, df in series.items():
        ls, _ = STYLES[label]
        for agent, g in df.groupby(df["agent"].astype(str), sort=False):
            ax.plot(g["t_s"], g["deviation_m"], ls=ls, color=colours[agent], lw=1.4)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance from the kinematic position [m]")
    ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color=colours[a], lw=2, label=a) for a in agents]
    handles += [Line2D([], [], color="0.3", ls=STYLES[k][0], label=STYLES[k][1]) for k in series]
    ax.legend(handles=handles, fontsize=9)
    ax.set_title("6-DOF deviation from the kinematic trajectory")
    return _save(fig, path, dpi)


def write_comparison(
    out_dir: str | Path,
    *,
    plots: bool = True,
    dpi: int = 100,
    plots_dir: str | Path | None = None,
    table: bool = True,
) -> Path:
    """Read ``out_dir/{kinematic,jsbsim[,jsbsim_open_loop]}``; write ``tracking.csv`` and figures.

    Figures go to ``plots_dir`` (default ``out_dir/plots``); ``table=False`` draws the
    figures only (``atm-dnf plot``).

    Returns
    -------
    Path
        ``out_dir / "tracking.csv"``.
    """
    out = Path(out_dir)
    kin = read_run_folder(out / KINEMATIC)
    jsb = read_run_folder(out / JSBSIM)
    ol = read_run_folder(out / OPEN_LOOP) if is_complete(out / OPEN_LOOP) else None
    path = out / "tracking.csv"
    if table:
        tracking_table(kin, jsb, ol).to_csv(path, index=False)
    figures = Path(plots_dir) if plots_dir is not None else out / "plots"
    if plots:
        runs = {KINEMATIC: kin.states, JSBSIM: jsb.states}
        series = {JSBSIM: deviation_series(kin.states, jsb.states)}
        if ol is not None:
            runs[OPEN_LOOP] = ol.states
            series[OPEN_LOOP] = deviation_series(kin.states, ol.states)
        world = kin.scenario_table().get("world", {})
        origin = world.get("origin_alt_m") if isinstance(world, Mapping) else None
        plot_trajectory_overlay(
            runs,
            kin.goals_m(),
            figures / "compare_trajectories.png",
            origin_alt_m=float(origin) if isinstance(origin, int | float) else None,
            dpi=dpi,
        )
        plot_deviation(series, figures / "compare_deviation.png", dpi=dpi)
    return path
