"""Figures of a run folder: trajectories (three views), pair distances, Phi and V.

Pipeline position: ``run folder --analysis--> plots/*.png``. Everything here
reads files (or DataFrames read from them), never the simulator. Figures are
built on :class:`matplotlib.figure.Figure` with an Agg canvas, so no pyplot
state and no global backend switch: safe in notebooks, threads and workers.

Frames: positions in ``states.csv`` are NED [m]. Views are drawn with east to
the right, north up (top view) and altitude ``-z`` up (3D and side views), as
the paper's Figs. 4-7.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from atm_dnf.run.reader import read_run_folder

__all__ = [
    "plot_pair_distances",
    "plot_phi_and_v",
    "plot_run_folder",
    "plot_trajectories_3views",
]

DEFAULT_DPI = 100
TRAJECTORY_SIZE_IN = (16.0, 5.6)
DISTANCE_SIZE_IN = (10.0, 5.6)
PHI_SIZE_IN = (10.0, 7.5)

Goals = Mapping[str, Sequence[float]]
"""Agent id -> goal position (x north, y east, z down) [m]."""


def _agents(states: pd.DataFrame) -> list[str]:
    """Agent ids in order of first appearance."""
    return [str(a) for a in pd.unique(states["agent"])]


def _colours(n: int) -> list[Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _save(fig: Figure, out_path: str | Path, dpi: int) -> Path:
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=dpi)
    return out


def _per_agent(states: pd.DataFrame) -> dict[str, pd.DataFrame]:
    ordered = states.sort_values("t_s", kind="stable")
    return {agent: ordered[ordered["agent"].astype(str) == agent] for agent in _agents(states)}


def plot_trajectories_3views(
    states_df: pd.DataFrame,
    goals: Goals,
    out_path: str | Path,
    *,
    world_radius_m: float | None = None,
    title: str = "Trajectories",
    dpi: int = DEFAULT_DPI,
    size_in: tuple[float, float] = TRAJECTORY_SIZE_IN,
) -> Path:
    """3D view, top view (north up, east right) and side view of every trajectory.

    Parameters
    ----------
    states_df : DataFrame
        ``states.csv``: one row per (time, agent) with ``t_s, agent, x_m, y_m, z_m`` (NED).
    goals : mapping of agent id to 3 floats
        Goal positions, NED [m]; agents without a goal get no goal marker.
    out_path : path
        PNG written here (parents created).
    world_radius_m : float, optional
        Draws the workspace boundary (dashed) in the planar views.
    title, dpi, size_in
        Figure title, resolution and size [inch]; the PNG is
        ``size_in * dpi`` pixels.

    Returns
    -------
    Path
        ``out_path``.
    """
    fig = Figure(figsize=size_in, layout="constrained")
    grid = fig.add_gridspec(1, 3, width_ratios=(1.25, 1.0, 1.0))
    ax3d = fig.add_subplot(grid[0, 0], projection="3d")
    ax_top = fig.add_subplot(grid[0, 1])
    ax_side = fig.add_subplot(grid[0, 2])
    tracks = _per_agent(states_df)
    colours = _colours(len(tracks))
    for colour, (agent, track) in zip(colours, tracks.items(), strict=True):
        north, east, up = track["x_m"].to_numpy(), track["y_m"].to_numpy(), -track["z_m"].to_numpy()
        ax3d.plot(east, north, up, color=colour, lw=1.6, label=agent)
        ax_top.plot(east, north, color=colour, lw=1.6, label=agent)
        ax_side.plot(north, up, color=colour, lw=1.6, label=agent)
        ax3d.scatter([east[0]], [north[0]], [up[0]], color=colour, marker="o", s=30)
        ax_top.plot(east[0], north[0], "o", color=colour, ms=6)
        ax_side.plot(north[0], up[0], "o", color=colour, ms=6)
        if agent in goals:
            gn, ge, gd = (float(v) for v in goals[agent])
            ax3d.scatter([ge], [gn], [-gd], color=colour, marker="*", s=110, edgecolors="k")
            ax_top.plot(ge, gn, "*", color=colour, ms=13, mec="k", mew=0.6)
            ax_side.plot(gn, -gd, "*", color=colour, ms=13, mec="k", mew=0.6)
    points = _all_points(states_df, goals)
    _equal_3d(ax3d, points)
    ax3d.set_xlabel("east y [m]", labelpad=6)
    ax3d.set_ylabel("north x [m]", labelpad=6)
    ax3d.set_zlabel("up -z [m] (from the origin)", labelpad=10)
    ax3d.tick_params(labelsize=8)
    ax3d.set_title("3D view")
    ax3d.view_init(elev=22, azim=-55)
    ax_top.set_xlabel("east y [m]")
    ax_top.set_ylabel("north x [m]")
    ax_top.set_title("top view (north up)")
    ax_side.set_xlabel("north x [m]")
    ax_side.set_ylabel("up -z [m] (from the origin)")
    ax_side.set_title("side view (looking west, north right)")
    for ax in (ax_top, ax_side):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        if world_radius_m is not None:
            theta = np.linspace(0.0, 2.0 * np.pi, 361)
            ax.plot(world_radius_m * np.cos(theta), world_radius_m * np.sin(theta), "k--", lw=0.8)
    handles = [Line2D([], [], color=c, lw=2, label=a) for c, a in zip(colours, tracks, strict=True)]
    handles += [
        Line2D([], [], ls="", marker="o", color="0.4", label="start"),
        Line2D([], [], ls="", marker="*", color="0.4", mec="k", ms=12, label="goal"),
    ]
    if world_radius_m is not None:
        handles.append(Line2D([], [], ls="--", color="k", lw=0.8, label="workspace boundary"))
    ax_side.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)
    fig.suptitle(title)
    return _save(fig, out_path, dpi)


def _all_points(states: pd.DataFrame, goals: Goals) -> np.ndarray:
    """(P, 3) points in plot axes (east, north, up) [m] of every track and goal."""
    pts = [states[["y_m", "x_m", "z_m"]].to_numpy(dtype=float) * np.array([1.0, 1.0, -1.0])]
    if goals:
        g = np.array([list(v) for v in goals.values()], dtype=float).reshape(-1, 3)
        pts.append(g[:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0]))
    return np.concatenate(pts)


def _equal_3d(ax: Any, points: np.ndarray) -> None:
    """Equal scale on the three axes of a 3D plot: a cube around all points."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    half = 0.5 * float(np.max(high - low)) * 1.05 or 1.0
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0), zoom=0.88)


def pair_distances(states_df: pd.DataFrame) -> tuple[np.ndarray, dict[tuple[str, str], np.ndarray]]:
    """Centre distances of every pair of agents over time.

    Returns
    -------
    t_s : ndarray, shape (T,)
        Times present for every agent [s].
    distances : dict (agent_a, agent_b) -> ndarray, shape (T,)
        ``|p_a - p_b|`` [m], pairs in agent order (a before b).
    """
    agents = _agents(states_df)
    wide = states_df.pivot_table(index="t_s", columns="agent", values=["x_m", "y_m", "z_m"])
    wide = wide.dropna()
    t = wide.index.to_numpy(dtype=float)
    pos = {
        a: np.stack([wide[(c, a)].to_numpy(dtype=float) for c in ("x_m", "y_m", "z_m")], axis=-1)
        for a in agents
    }
    return t, {
        (a, b): np.linalg.norm(pos[a] - pos[b], axis=-1)
        for a, b in itertools.combinations(agents, 2)
    }


def plot_pair_distances(
    states_df: pd.DataFrame,
    clearance_by_pair: Mapping[tuple[str, str], float] | float,
    out_path: str | Path,
    *,
    title: str = "Pairwise centre distances",
    dpi: int = DEFAULT_DPI,
    size_in: tuple[float, float] = DISTANCE_SIZE_IN,
) -> Path:
    """All pairwise centre distances over time with the clearance line(s), as Fig. 7.

    Parameters
    ----------
    states_df : DataFrame
        ``states.csv`` rows (``t_s, agent, x_m, y_m, z_m``).
    clearance_by_pair : mapping (agent_a, agent_b) -> float, or float
        Clearance r_a + r_b [m] per pair (either order of the pair), or one
        value for all. Equal clearances are drawn as one dashed line.
    out_path : path
        PNG written here.
    title, dpi, size_in
        As :func:`plot_trajectories_3views`.
    """
    t, distances = pair_distances(states_df)
    fig = Figure(figsize=size_in, layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    colours = _colours(len(distances))
    clearances = {pair: _clearance(clearance_by_pair, pair) for pair in distances}
    single = len({c for c in clearances.values() if c is not None}) <= 1
    for colour, (pair, d) in zip(colours, distances.items(), strict=True):
        ax.plot(t, d, color=colour, lw=1.5, label=f"{pair[0]}-{pair[1]}")
        c = clearances[pair]
        if c is not None and not single:
            ax.axhline(c, color=colour, ls="--", lw=1.0)
    values = [c for c in clearances.values() if c is not None]
    if values and single:
        ax.axhline(values[0], color="k", ls="--", lw=1.2, label=f"clearance {values[0]:.3g} m")
    elif values:
        ax.plot([], [], color="0.3", ls="--", label="clearance r_a + r_b (pair colour)")
    top = max([float(np.max(d)) for d in distances.values()] + values + [0.0])
    ax.set_ylim(0.0, 1.05 * top if top > 0 else 1.0)
    if len(t):
        ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("centre distance |p_a - p_b| [m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    return _save(fig, out_path, dpi)


def _clearance(
    clearance_by_pair: Mapping[tuple[str, str], float] | float, pair: tuple[str, str]
) -> float | None:
    if isinstance(clearance_by_pair, (int, float)):
        return float(clearance_by_pair)
    for key in (pair, (pair[1], pair[0])):
        if key in clearance_by_pair:
            return float(clearance_by_pair[key])
    return None


def plot_phi_and_v(
    states_df: pd.DataFrame,
    out_path: str | Path,
    *,
    title: str = "Navigation functions",
    dpi: int = DEFAULT_DPI,
    size_in: tuple[float, float] = PHI_SIZE_IN,
) -> Path:
    """Phi_i of every agent (top) and the Lyapunov function V (bottom) over time.

    Parameters
    ----------
    states_df : DataFrame
        ``states.csv`` rows with ``t_s, agent, phi`` and ``lyapunov`` (V, the
        same on every row of one time); without ``lyapunov`` the bottom panel
        says so.
    out_path : path
        PNG written here.
    title, dpi, size_in
        As :func:`plot_trajectories_3views`.
    """
    fig = Figure(figsize=size_in, layout="constrained")
    ax_phi, ax_v = fig.subplots(2, 1, sharex=True)
    tracks = _per_agent(states_df)
    for colour, (agent, track) in zip(_colours(len(tracks)), tracks.items(), strict=True):
        ax_phi.plot(track["t_s"], track["phi"], color=colour, lw=1.5, label=agent)
    ax_phi.set_ylabel("Phi_i [-]")
    ax_phi.set_title("navigation function Phi_i of each agent")
    ax_phi.grid(True, alpha=0.3)
    ax_phi.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9)
    if "lyapunov" in states_df.columns:
        v = states_df.groupby("t_s", sort=True)["lyapunov"].first()
        ax_v.plot(v.index.to_numpy(dtype=float), v.to_numpy(dtype=float), color="k", lw=1.6)
    else:
        ax_v.text(0.5, 0.5, "no lyapunov column in states.csv", ha="center",
                  transform=ax_v.transAxes)  # fmt: skip
    ax_v.set_ylabel("V [-]")
    ax_v.set_title("Lyapunov function V")
    ax_v.set_xlabel("time t [s]")
    ax_v.grid(True, alpha=0.3)
    fig.suptitle(title)
    return _save(fig, out_path, dpi)


def plot_run_folder(
    run_dir: str | Path, *, out_dir: str | Path | None = None, dpi: int = DEFAULT_DPI
) -> list[Path]:
    """Make every figure of a run folder into ``out_dir`` (default ``run_dir/plots/``).

    Reads the folder through :func:`atm_dnf.run.reader.read_run_folder`:
    ``states.csv`` (required), ``pairs.csv`` (clearances), ``manifest.json``
    or ``scenario.toml`` (goals, workspace radius).

    Returns
    -------
    list of Path
        ``trajectories.png``, ``pair_distances.png`` (when there are at least
        two agents) and ``phi_v.png``.
    """
    run_dir = Path(run_dir)
    folder = read_run_folder(run_dir)
    states = folder.states
    plots = Path(out_dir) if out_dir is not None else run_dir / "plots"
    name = folder.name
    out = [
        plot_trajectories_3views(
            states,
            folder.goals_m(),
            plots / "trajectories.png",
            world_radius_m=folder.world_radius_m(),
            title=f"{name}: trajectories",
            dpi=dpi,
        )
    ]
    if len(_agents(states)) >= 2:
        out.append(
            plot_pair_distances(
                states,
                folder.clearances_m(),
                plots / "pair_distances.png",
                title=f"{name}: pairwise centre distances",
                dpi=dpi,
            )
        )
    out.append(plot_phi_and_v(states, plots / "phi_v.png", title=f"{name}: Phi_i and V", dpi=dpi))
    return out
