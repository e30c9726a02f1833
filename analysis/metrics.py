"""Airspace metrics of one run, computed from its run folder's tables only.

Pipeline position: ``run folder --analysis--> metrics`` (the batch reports
collect them). Inputs are the DataFrames of :mod:`atm_dnf.run.reader`
(``states.csv``, ``summary.csv``) and the manifest's resolved scenario; the
simulator is never imported.

Definitions (NED frame: horizontal = (x, y), vertical = z):

* **separation** of a pair at an instant: 3D distance between centres,
  horizontal distance, vertical distance ``|dz|``. Minima are taken over
  the log samples where both aircraft are active *and* over the straight
  segments between consecutive samples (closed-form closest approach of
  linear relative motion), so two straight trajectories give their exact closest
  approach whatever the log rate. The 3D minimum is ``closest_approach_m``
  (at ``time_of_closest_approach_s``, interpolated); it is never above
  ``pairs.csv``'s ``min_distance_m``, which is the minimum over the log
  samples only (:func:`atm_dnf.run.summary.summarise_pairs`).
* **loss of separation** against a minimum (H, V): horizontal < H *and*
  vertical < V; against the DNF clearance: 3D distance < r_a + r_b. An
  *event* is a maximal run of consecutive log samples in loss; its
  *duration* counts each sample in loss as held until the next sample
  (error at most one log period per event boundary).
* **severity** of a loss: the largest normalised intrusion over the event,
  ``1 - d / (r_a + r_b)`` for the clearance, ``min(1 - h/H, 1 - v/V)`` for
  a cylinder: 0 at the boundary, 1 at coincident centres (0 when no loss).
* **time to goal**: the run's ``reach_time_s`` (NaN if the goal was not
  reached); ``summary.csv`` folders older than ``reached_goal`` are read
  through ``arrived`` / ``arrival_time_s``.
* **minima where they apply**: ICAO, DO-365 and NMAC are distances between
  aircraft, so they are evaluated only in runs at physical scale: the
  ``flyable`` speed policy with an aircraft profile for every agent
  (:func:`physical_scale_reason`). Elsewhere (the paper's world, speeds in
  world radii per second) their columns are NaN and ``minima_reason`` says
  why; the DNF clearance is always evaluated.
* **path stretch**: flown path length (while active) over the straight
  line from the start to the goal.
* **control effort**, the same definitions for every resolver, from the
  logged commands: ``effort_omega_rad2ps`` = integral of ``|omega|^2``
  over the active time, the commanded Euler rates held between log samples
  (rad^2/s); ``effort_speed_mps`` =
  total variation ``sum |u_{k+1} - u_k|`` of the commanded speed (m/s);
  ``peak_omega_radps`` = largest ``|omega|`` and ``peak_u_mps`` = largest
  ``|u|`` over the active log samples; split, with the same definition,
  into ``effort_feedback_rad2ps`` (the part ``-k_phi (phi - phi_hat)`` of
  (3b), (3c): ``omega - omega_feedforward``) and ``effort_feedforward_rad2ps``
  (the DNF's ``d/dt phi_hat``, ``states.csv``'s ``omega_feedforward_*``;
  zero for the baselines). The two parts need not add up to the total
  (cross term).
* **time saturated**: log periods in which the envelope clipped a command [s];
  ``saturated_fraction`` = that time over the active time (time on an
  envelope limit).
* **kinematic vs 6-DOF deviation**: RMS and maximum of the 3D position
  difference between two runs of one scenario, on their common log times.
* **links** (MAVLink runs): delivery ratio = delivered / (delivered +
  dropped + rejected) over all receivers; mean track age = mean of the
  receivers' ``mean_track_age_s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from atm_dnf.scenario.memory import ALL_PAIRS_MAX_AGENTS

FT_M = 0.3048  # [m] per foot
NM_M = 1852.0  # [m] per nautical mile


@dataclass(frozen=True)
class SeparationMinimum:
    """A separation standard.

    Attributes
    ----------
    name : str
        Column-name tag (``los_<name>_count`` ...).
    horizontal_m, vertical_m : float or None
        Cylinder radius and half-height [m]; both None = the DNF clearance
        sphere of radius ``r_a + r_b``.
    """

    name: str
    horizontal_m: float | None = None
    vertical_m: float | None = None


MINIMA: Mapping[str, SeparationMinimum] = MappingProxyType(
    {
        "dnf": SeparationMinimum("dnf"),
        "icao": SeparationMinimum("icao", 5.0 * NM_M, 1000.0 * FT_M),
        "do365": SeparationMinimum("do365", 4000.0 * FT_M, 450.0 * FT_M),
        "nmac": SeparationMinimum("nmac", 500.0 * FT_M, 100.0 * FT_M),
    }
)
"""The selectable minima: DNF clearance, ICAO 5 NM / 1000 ft, DO-365 well clear
4000 ft / 450 ft, NMAC 500 ft / 100 ft."""


@dataclass(frozen=True)
class Trajectories:
    """``states.csv`` as arrays (T log samples x N agents).

    Attributes
    ----------
    t_s : ndarray, shape (T,)
    agents : list of str, length N
    position_m : ndarray, shape (T, N, 3)
    active, saturated : ndarray of bool, shape (T, N)
    u_mps : ndarray, shape (T, N)
    omega_radps : ndarray, shape (T, N, 3)
    omega_feedforward_radps : ndarray, shape (T, N, 3)
        The feed-forward part of ``omega_radps`` (zero where ``states.csv`` has none).
    """

    t_s: np.ndarray
    agents: list[str]
    position_m: np.ndarray
    active: np.ndarray
    saturated: np.ndarray
    u_mps: np.ndarray
    omega_radps: np.ndarray
    omega_feedforward_radps: np.ndarray

    @property
    def dt_s(self) -> np.ndarray:
        """Sample-and-hold weight of each sample [s], shape (T,): ``t[k+1] - t[k]``, 0 for the last.

        A logged value is taken to hold until the next sample, so integrals
        are left Riemann sums over the logged interval.
        """
        if len(self.t_s) < 2:
            return np.zeros(len(self.t_s))
        return np.append(np.diff(self.t_s), 0.0)


def trajectories_from_states(
    states: pd.DataFrame, agents: Sequence[str] | None = None
) -> Trajectories:
    """Reshape ``states.csv`` (time-major, one row per (time, agent)) into arrays.

    Parameters
    ----------
    states : DataFrame
        Columns ``t_s, agent, x_m, y_m, z_m, u_mps, omega_*_radps`` and
        optionally ``active``, ``saturated``.
    agents : sequence of str, optional
        Agent order; default: order of first appearance.
    """
    ids = list(agents) if agents is not None else list(dict.fromkeys(states["agent"].astype(str)))
    df = states.assign(agent=states["agent"].astype(str))
    df = df.set_index(["t_s", "agent"]).sort_index()
    t = np.unique(states["t_s"].to_numpy(dtype=float))
    full = pd.MultiIndex.from_product([t, ids], names=["t_s", "agent"])
    df = df.reindex(full)
    n_t, n = len(t), len(ids)

    def col(name: str, fill: float) -> np.ndarray:
        if name not in df:
            return np.full((n_t, n), fill)
        return df[name].to_numpy(dtype=float, na_value=fill).reshape(n_t, n)

    pos = np.stack([col("x_m", np.nan), col("y_m", np.nan), col("z_m", np.nan)], axis=-1)
    present = np.all(np.isfinite(pos), axis=-1)
    active = (col("active", 1.0) > 0.5) & present
    axes = ("bank", "elevation", "azimuth")
    omega = np.stack([col(f"omega_{k}_radps", 0.0) for k in axes], axis=-1)
    feedforward = np.stack([col(f"omega_feedforward_{k}_radps", 0.0) for k in axes], axis=-1)
    return Trajectories(
        t_s=t,
        agents=ids,
        position_m=pos,
        active=active,
        saturated=col("saturated", 0.0) > 0.5,
        u_mps=col("u_mps", 0.0),
        omega_radps=omega,
        omega_feedforward_radps=feedforward,
    )


def _segment_min(rel: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """Minimum norm of piecewise-linear ``rel`` (T, D) over samples/segments where ``ok``.

    Returns (minimum, fractional sample index of the minimum); (inf, nan) if never ok.
    """
    best, where = math.inf, math.nan
    norms = np.linalg.norm(rel, axis=-1)
    if np.any(ok):
        k = int(np.argmin(np.where(ok, norms, np.inf)))
        best, where = float(norms[k]), float(k)
    seg = ok[:-1] & ok[1:]
    if np.any(seg):
        a, b = rel[:-1][seg], rel[1:][seg]
        d = b - a
        dd = np.einsum("kd,kd->k", d, d)
        s = np.clip(-np.einsum("kd,kd->k", a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        s = np.where(dd > 0, s, 0.0)
        m = np.linalg.norm(a + s[:, None] * d, axis=-1)
        j = int(np.argmin(m))
        if m[j] < best:
            best, where = float(m[j]), float(np.flatnonzero(seg)[j] + s[j])
    return best, where


def _events(mask: np.ndarray) -> int:
    """Number of maximal runs of True in a boolean series."""
    if mask.size == 0:
        return 0
    return int(mask[0]) + int(np.sum(mask[1:] & ~mask[:-1]))


def pair_reach_clearances(
    radius: np.ndarray, minima: Sequence[SeparationMinimum], reach_clearances: float
) -> float:
    """The reach, in clearances, within which :func:`evaluated_pairs` keeps a pair at scale.

    ``reach_clearances`` clearances, or more where a minimum's cylinder reaches further:
    a loss of a cylinder (H, V) at a log sample means a centre distance below
    ``hypot(H, V)`` there, so the reach covers ``hypot(H, V)`` for the smallest
    clearance ``2 min(r)``.
    """
    smallest = 2.0 * float(np.min(radius)) if radius.size else 0.0
    reach = reach_clearances
    for m in minima:
        if m.horizontal_m is not None and m.vertical_m is not None and smallest > 0.0:
            reach = max(reach, math.hypot(m.horizontal_m, m.vertical_m) / smallest)
    return reach


def evaluated_pairs(
    trajectories: Trajectories,
    radius_m: Mapping[str, float],
    minima: Sequence[SeparationMinimum],
    all_pairs_max_agents: int,
) -> list[tuple[int, int]]:
    """The agent index pairs ``(a, b)``, ``a < b``, that :func:`pair_metrics` evaluates, in order.

    Every pair up to ``all_pairs_max_agents`` agents; beyond (airspace-sized traffic),
    the pairs whose centres came within :func:`pair_reach_clearances` of each other at
    a log sample while both were active (``pairs.csv``'s rule,
    :func:`atm_dnf.run.summary.near_pair_samples`, with the reach widened to the
    minima's cylinders), so every loss of separation at a log sample is among them.
    """
    n = len(trajectories.agents)
    if n <= all_pairs_max_agents:
        return [(a, b) for a in range(n) for b in range(a + 1, n)]
    from atm_dnf.run.summary import PAIR_REACH_CLEARANCES, near_pair_samples

    radius = np.array([float(radius_m[i]) for i in trajectories.agents])
    reach = pair_reach_clearances(radius, minima, PAIR_REACH_CLEARANCES)
    near = near_pair_samples(trajectories.position_m, trajectories.active, radius, reach)
    unique = np.unique(np.stack([near.a, near.b], axis=1), axis=0)
    return [(int(a), int(b)) for a, b in unique]


def pair_metrics(
    trajectories: Trajectories,
    radius_m: Mapping[str, float],
    minima: Sequence[SeparationMinimum] = tuple(MINIMA.values()),
    all_pairs_max_agents: int = ALL_PAIRS_MAX_AGENTS,
) -> pd.DataFrame:
    """One row per evaluated pair of agents: separation minima and losses of separation.

    Columns: ``agent_a, agent_b, clearance_m, closest_approach_m, time_of_closest_approach_s,
    min_horizontal_m, min_vertical_m`` and, for every minimum ``<name>``,
    ``los_<name>_count, los_<name>_duration_s, los_<name>_severity``. Every pair up
    to ``all_pairs_max_agents`` agents, beyond only the near ones
    (:func:`evaluated_pairs`).
    """
    rows = []
    dt = trajectories.dt_s
    t = trajectories.t_s
    for a, b in evaluated_pairs(trajectories, radius_m, minima, all_pairs_max_agents):
        ida, idb = trajectories.agents[a], trajectories.agents[b]
        clearance = float(radius_m[ida]) + float(radius_m[idb])
        rel = trajectories.position_m[:, b] - trajectories.position_m[:, a]
        ok = trajectories.active[:, a] & trajectories.active[:, b]
        rel = np.where(ok[:, None], rel, 0.0)
        d_min, k_min = _segment_min(rel, ok)
        h_min, _ = _segment_min(rel[:, :2], ok)
        v_min, _ = _segment_min(rel[:, 2:], ok)
        if math.isfinite(k_min):
            k0 = math.floor(k_min)
            k1 = min(k0 + 1, len(t) - 1)
            t_min = float(t[k0] + (k_min - k0) * (t[k1] - t[k0]))
        else:
            t_min = math.nan
        row: dict[str, Any] = {
            "agent_a": ida,
            "agent_b": idb,
            "clearance_m": clearance,
            "closest_approach_m": d_min if math.isfinite(d_min) else math.nan,
            "time_of_closest_approach_s": t_min,
            "min_horizontal_m": h_min if math.isfinite(h_min) else math.nan,
            "min_vertical_m": v_min if math.isfinite(v_min) else math.nan,
        }
        d3 = np.linalg.norm(rel, axis=-1)
        dh = np.linalg.norm(rel[:, :2], axis=-1)
        dv = np.abs(rel[:, 2])
        for m in minima:
            if m.horizontal_m is None or m.vertical_m is None:
                intrusion = 1.0 - d3 / clearance
            else:
                intrusion = np.minimum(1.0 - dh / m.horizontal_m, 1.0 - dv / m.vertical_m)
            loss = ok & (intrusion > 0.0)
            row[f"los_{m.name}_count"] = _events(loss)
            row[f"los_{m.name}_duration_s"] = float(np.sum(dt[loss]))
            row[f"los_{m.name}_severity"] = float(np.max(intrusion[loss])) if loss.any() else 0.0
        rows.append(row)
    return pd.DataFrame(rows)


def agent_metrics(
    trajectories: Trajectories,
    goal_m: Mapping[str, Sequence[float]],
    summary: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per agent: time to goal, path stretch, control effort, time saturated.

    Parameters
    ----------
    trajectories : Trajectories
    goal_m : mapping agent -> 3 floats
        Goal positions, NED [m].
    summary : DataFrame, optional
        ``summary.csv`` (``reached_goal``, ``reach_time_s``, ``settled``;
        older folders: ``arrived``, ``arrival_time_s``).
    """
    dt = trajectories.dt_s
    reached, arrival, settled = _outcomes(summary)
    rows = []
    for i, ident in enumerate(trajectories.agents):
        act = trajectories.active[:, i]
        pos = trajectories.position_m[:, i]
        seg = act[:-1]
        step = np.linalg.norm(np.diff(np.where(act[:, None], pos, 0.0), axis=0), axis=-1)
        path = float(np.sum(step[seg & act[1:]]))
        first = int(np.argmax(act)) if act.any() else 0
        straight = float(np.linalg.norm(np.asarray(goal_m[ident], dtype=float) - pos[first]))
        omega2 = np.sum(trajectories.omega_radps[:, i] ** 2, axis=-1)
        feedforward = trajectories.omega_feedforward_radps[:, i]
        ff2 = np.sum(feedforward**2, axis=-1)
        fb2 = np.sum((trajectories.omega_radps[:, i] - feedforward) ** 2, axis=-1)
        du = np.abs(np.diff(trajectories.u_mps[:, i]))
        ok_reached = reached.get(ident, False)
        active_time = float(np.sum(dt[act]))
        time_saturated = float(np.sum(dt[act & trajectories.saturated[:, i]]))
        omega_norm = np.linalg.norm(trajectories.omega_radps[act, i], axis=-1)
        u_abs = np.abs(trajectories.u_mps[act, i])
        rows.append(
            {
                "agent": ident,
                "reached_goal": ok_reached,
                "settled": settled.get(ident, False),
                "time_to_goal_s": arrival.get(ident, math.nan) if ok_reached else math.nan,
                "path_length_m": path,
                "straight_line_m": straight,
                "path_stretch": path / straight if straight > 0 else math.nan,
                "effort_omega_rad2ps": float(np.sum((omega2 * dt)[act])),
                "effort_feedback_rad2ps": float(np.sum((fb2 * dt)[act])),
                "effort_feedforward_rad2ps": float(np.sum((ff2 * dt)[act])),
                "effort_speed_mps": float(np.sum(du[seg & act[1:]])),
                "peak_omega_radps": float(np.max(omega_norm)) if len(omega_norm) else math.nan,
                "peak_u_mps": float(np.max(u_abs)) if len(u_abs) else math.nan,
                "time_saturated_s": time_saturated,
                "saturated_fraction": time_saturated / active_time if active_time > 0 else 0.0,
            }
        )
    return pd.DataFrame(rows)


def _outcomes(
    summary: pd.DataFrame | None,
) -> tuple[dict[str, bool], dict[str, float], dict[str, bool]]:
    """(reached_goal, reach time [s], settled) by agent from ``summary.csv``.

    Folders written before ``reached_goal`` existed have only ``arrived`` /
    ``arrival_time_s`` (position and heading): they stand in for both.
    """
    reached: dict[str, bool] = {}
    times: dict[str, float] = {}
    settled: dict[str, bool] = {}
    if summary is None or "agent" not in summary:
        return reached, times, settled
    new = "reached_goal" in summary
    for _, r in summary.iterrows():
        ident = str(r["agent"])
        if new:
            reached[ident] = bool(r["reached_goal"])
            times[ident] = float(r.get("reach_time_s", math.nan))
            settled[ident] = bool(r.get("settled", False))
        else:
            reached[ident] = settled[ident] = bool(r.get("arrived", False))
            times[ident] = float(r.get("arrival_time_s", math.nan))
    return reached, times, settled


def physical_scale_reason(manifest: Mapping[str, Any]) -> str:
    """Why the ICAO / DO-365 / NMAC minima do not apply to a run; ``""`` when they do.

    A run is at physical scale when it flies the ``flyable`` speed policy and
    every agent has an aircraft profile: positions are then metres of an
    airspace flown by aircraft. Under the paper policy the world is the
    paper's dimensionless workspace (speeds in world radii per second).
    """
    scenario = manifest.get("scenario", {}) if isinstance(manifest, Mapping) else {}
    sim = scenario.get("simulation", {}) if isinstance(scenario, Mapping) else {}
    policy = sim.get("speed_policy") if isinstance(sim, Mapping) else None
    if policy != "flyable":
        return f"not at physical scale: speed_policy {policy or 'paper'!s} (not flyable)"
    agents = scenario.get("agents", ())
    missing = [str(a.get("id")) for a in agents if not a.get("aircraft")]
    if missing:
        return "not at physical scale: no aircraft profile for " + ", ".join(missing)
    return ""


def livelocked_agents(
    trajectories: Trajectories,
    goal_m: Mapping[str, Sequence[float]],
    radius_m: Mapping[str, float],
    agents: pd.DataFrame,
) -> int:
    """Agents that circle without closing on their goals (the run monitors' livelock).

    Computed from the logged track, so that folders written before the
    monitors existed are measured the same way.
    """
    from atm_dnf.run.monitors import livelock_start

    reached = dict(zip(agents["agent"], agents["reached_goal"], strict=True))
    count = 0
    for i, ident in enumerate(trajectories.agents):
        act = trajectories.active[:, i]
        start = livelock_start(
            trajectories.t_s[act],
            trajectories.position_m[act, i],
            np.asarray(goal_m[ident], dtype=float),
            bool(reached.get(ident, False)),
            float(radius_m[ident]),
        )
        count += int(not math.isnan(start))
    return count


def link_metrics(summary: pd.DataFrame) -> dict[str, float]:
    """Delivery ratio and mean track age from ``summary.csv`` (NaN without MAVLink)."""
    if "msgs_delivered" not in summary:
        return {"delivery_ratio": math.nan, "mean_track_age_s": math.nan}
    delivered = float(summary["msgs_delivered"].sum())
    lost = sum(float(summary[c].sum()) for c in ("msgs_dropped", "msgs_rejected") if c in summary)
    total = delivered + lost
    age = summary["mean_track_age_s"] if "mean_track_age_s" in summary else pd.Series(dtype=float)
    return {
        "delivery_ratio": delivered / total if total > 0 else math.nan,
        "mean_track_age_s": float(age.mean()) if age.notna().any() else math.nan,
    }


def model_deviation(states_a: pd.DataFrame, states_b: pd.DataFrame) -> pd.DataFrame:
    """Per agent: RMS, maximum and final 3D position difference of two runs [m].

    Compared on the log times present in both (``t_s`` rounded to 1 ns) while
    the agent is active in both.
    """
    cols = ["t_s", "agent", "x_m", "y_m", "z_m"]
    a = states_a[cols + (["active"] if "active" in states_a else [])].copy()
    b = states_b[cols + (["active"] if "active" in states_b else [])].copy()
    for df in (a, b):
        df["t_key"] = np.round(df["t_s"].to_numpy(dtype=float), 9)
        df["agent"] = df["agent"].astype(str)
        if "active" not in df:
            df["active"] = True
    m = a.merge(b, on=["t_key", "agent"], suffixes=("_a", "_b"))
    m = m[m["active_a"].astype(bool) & m["active_b"].astype(bool)]
    diff = m[["x_m_a", "y_m_a", "z_m_a"]].to_numpy() - m[["x_m_b", "y_m_b", "z_m_b"]].to_numpy()
    m = m.assign(dev=np.linalg.norm(diff, axis=1)).sort_values(["agent", "t_key"])
    rows = []
    for ident, g in m.groupby("agent", sort=False):
        dev = g["dev"].to_numpy()
        rows.append(
            {
                "agent": ident,
                "rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
                "max_deviation_m": float(np.max(dev)),
                "final_deviation_m": float(dev[-1]),
            }
        )
    return pd.DataFrame(
        rows, columns=["agent", "rms_deviation_m", "max_deviation_m", "final_deviation_m"]
    )


def scenario_agents(manifest: Mapping[str, Any]) -> tuple[dict[str, float], dict[str, list[float]]]:
    """(radius by agent [m], goal by agent [m]) from a run manifest's resolved scenario."""
    agents = manifest["scenario"]["agents"]
    radius = {str(a["id"]): float(a["radius_m"]) for a in agents}
    goal = {str(a["id"]): [float(v) for v in a["goal_m"]] for a in agents}
    return radius, goal


def run_metrics(
    states: pd.DataFrame,
    summary: pd.DataFrame,
    manifest: Mapping[str, Any],
    minima: Sequence[SeparationMinimum] = tuple(MINIMA.values()),
) -> dict[str, float]:
    """Flat per-run metrics (the numeric columns of ``batch_summary.csv``).

    Keys: ``min_separation_m``, ``min_separation_norm`` (over the pair's
    clearance), ``min_horizontal_m``, ``min_vertical_m``; per minimum
    ``los_<name>_count`` / ``_duration_s`` (sums over pairs), ``_severity``
    (max) and ``_pairs`` (pairs with a loss), NaN for the ICAO, DO-365 and
    NMAC minima when the run is not at physical scale (``physical_scale`` 0/1);
    ``reached_goal_fraction``, ``settled_fraction``, ``arrived_fraction`` (=
    ``settled_fraction``), ``reached_goal_all`` (0/1), ``time_to_goal_mean_s``,
    ``time_to_goal_max_s``, ``path_stretch_mean``, ``path_stretch_max`` (over
    agents that reached their goals), ``effort_omega_rad2ps``,
    ``effort_feedback_rad2ps``, ``effort_feedforward_rad2ps``,
    ``effort_speed_mps``, ``saturated_fraction`` (means over agents),
    ``peak_omega_radps``, ``peak_u_mps`` (max over agents),
    ``time_saturated_s`` (total), ``livelocked_agents`` and ``livelock_any``
    (0/1; :func:`atm_dnf.run.monitors.livelock_start` on the logged track),
    ``delivery_ratio``, ``mean_track_age_s``, ``simulated_time_s``.
    """
    radius, goal = scenario_agents(manifest)
    ids = [str(a["id"]) for a in manifest["scenario"]["agents"]]
    trajectories = trajectories_from_states(states, ids)
    pairs = pair_metrics(trajectories, radius, minima)
    agents = agent_metrics(trajectories, goal, summary)
    out: dict[str, float] = {}
    if len(pairs):
        out["min_separation_m"] = float(pairs["closest_approach_m"].min())
        out["min_separation_norm"] = float(
            (pairs["closest_approach_m"] / pairs["clearance_m"]).min()
        )
        out["min_horizontal_m"] = float(pairs["min_horizontal_m"].min())
        out["min_vertical_m"] = float(pairs["min_vertical_m"].min())
    else:
        for k in ("min_separation_m", "min_separation_norm", "min_horizontal_m", "min_vertical_m"):
            out[k] = math.nan
    physical = not physical_scale_reason(manifest)
    out["physical_scale"] = float(physical)
    for m in minima:
        if m.horizontal_m is not None and not physical:
            for suffix in ("count", "duration_s", "severity", "pairs"):
                out[f"los_{m.name}_{suffix}"] = math.nan
            continue
        count = pairs[f"los_{m.name}_count"] if len(pairs) else pd.Series(dtype=float)
        out[f"los_{m.name}_count"] = float(count.sum())
        out[f"los_{m.name}_duration_s"] = (
            float(pairs[f"los_{m.name}_duration_s"].sum()) if len(pairs) else 0.0
        )
        out[f"los_{m.name}_severity"] = (
            float(pairs[f"los_{m.name}_severity"].max()) if len(pairs) else 0.0
        )
        out[f"los_{m.name}_pairs"] = float((count > 0).sum())
    arrived = agents[agents["reached_goal"]]
    n_agents = len(agents)
    out["reached_goal_fraction"] = float(agents["reached_goal"].mean()) if n_agents else math.nan
    out["settled_fraction"] = float(agents["settled"].mean()) if n_agents else math.nan
    out["arrived_fraction"] = out["settled_fraction"]
    out["reached_goal_all"] = float(agents["reached_goal"].all()) if n_agents else math.nan
    out["time_to_goal_mean_s"] = _mean(arrived["time_to_goal_s"])
    out["time_to_goal_max_s"] = _max(arrived["time_to_goal_s"])
    out["path_stretch_mean"] = _mean(arrived["path_stretch"])
    out["path_stretch_max"] = _max(arrived["path_stretch"])
    out["effort_omega_rad2ps"] = _mean(agents["effort_omega_rad2ps"])
    out["effort_feedback_rad2ps"] = _mean(agents["effort_feedback_rad2ps"])
    out["effort_feedforward_rad2ps"] = _mean(agents["effort_feedforward_rad2ps"])
    out["effort_speed_mps"] = _mean(agents["effort_speed_mps"])
    out["saturated_fraction"] = _mean(agents["saturated_fraction"])
    out["peak_omega_radps"] = _max(agents["peak_omega_radps"])
    out["peak_u_mps"] = _max(agents["peak_u_mps"])
    out["time_saturated_s"] = float(agents["time_saturated_s"].sum())
    livelocked = livelocked_agents(trajectories, goal, radius, agents)
    out["livelocked_agents"] = float(livelocked)
    out["livelock_any"] = float(livelocked > 0)
    out.update(link_metrics(summary))
    out["simulated_time_s"] = float(trajectories.t_s[-1]) if len(trajectories.t_s) else 0.0
    return out


def _mean(s: pd.Series) -> float:
    return float(s.mean()) if s.notna().any() else math.nan


def _max(s: pd.Series) -> float:
    return float(s.max()) if s.notna().any() else math.nan
