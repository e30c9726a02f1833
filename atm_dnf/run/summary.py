"""Per-agent and per-pair outcome of one run, computed from its log arrays.

These are the numbers of ``summary.csv`` and ``pairs.csv``; the study metrics
of :mod:`analysis.metrics` go further and read run folders only.

Outcomes, each named for what it tests (tolerances in :class:`Tolerances`):

* ``reached_goal``: the aircraft's centre is within the position tolerance of
  its goal from some log sample on, to the end of the run (or to its capture,
  flyable policy). ``reach_time_s`` is that first sample (NaN if never).
* ``settled``: as ``reached_goal`` with the elevation and azimuth errors also
  within the angle tolerance. ``settle_time_s`` likewise.
* ``arrived`` / ``arrival_time_s`` are exactly ``settled`` / ``settle_time_s``,
  kept so that readers of older run folders keep working.

Under the flyable policy a captured aircraft (within its capture radius and
``capture_heading_deg`` of the goal course: :mod:`atm_dnf.run.capture`) has
reached its goal and settled at its capture time. Every angle error is wrapped
to (-pi, pi] (an elevation error of 2 pi is zero). The position tolerance is
``simulation.arrival_radius_m`` or, by default, 0.02 workspace radii (paper
policy) and the capture radius (flyable policy); the angle tolerance is
``simulation.arrival_angle_deg`` (default 10 degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial.distance import pdist

from atm_dnf.scenario.model import Scenario
from atm_dnf.state import FloatArray, wrap_angle


@dataclass(frozen=True)
class Tolerances:
    """Outcome tolerances of every aircraft.

    Attributes
    ----------
    radius_m : ndarray, shape (N,)
        Position tolerance of ``reached_goal`` and ``settled`` [m].
    angle_rad : float
        Elevation and azimuth tolerance of ``settled`` [rad] (errors wrapped
        to (-pi, pi] first).
    """

    radius_m: FloatArray
    angle_rad: float


def arrival_tolerances(scenario: Scenario, capture_radius_m: FloatArray | None) -> Tolerances:
    """The arrival radius and angle of the scenario's aircraft."""
    sim = scenario.simulation
    n = scenario.n_agents
    if sim.arrival_radius_m is not None:
        radius = np.full(n, sim.arrival_radius_m)
    elif capture_radius_m is not None:
        radius = np.asarray(capture_radius_m, dtype=float)
    else:
        radius = np.full(n, 0.02 * scenario.world.radius_m)
    return Tolerances(radius, float(np.radians(sim.arrival_angle_deg)))


def first_of_final_run(inside: np.ndarray) -> int:
    """Index of the first sample of the final run of True in ``inside`` (T,); -1 if it ends False.

    The sample from which a condition holds to the end: ``inside[k:]`` all
    True, ``inside[k - 1]`` False (or ``k = 0``).
    """
    if len(inside) == 0 or not inside[-1]:
        return -1
    outside = np.flatnonzero(~inside)
    return int(outside[-1]) + 1 if len(outside) else 0


def pair_distances(position_m: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """Centre distances of every pair over time.

    Parameters
    ----------
    position_m : ndarray, shape (T, N, 3)

    Returns
    -------
    pairs : ndarray of int, shape (P, 2)
        (a, b) with a < b.
    distance_m : ndarray, shape (T, P)
        :func:`scipy.spatial.distance.pdist` of each sample, whose pair order
        is ``np.triu_indices(N, k=1)``.
    """
    t_count, n = position_m.shape[:2]
    a, b = np.triu_indices(n, k=1)
    distance = np.empty((t_count, len(a)))
    for k in range(t_count):
        distance[k] = pdist(position_m[k])
    return np.stack([a, b], axis=1), distance


def summarise_agents(
    scenario: Scenario,
    t_s: FloatArray,
    position_m: FloatArray,
    orientation_rad: FloatArray,
    active: np.ndarray,
    saturated: np.ndarray,
    guard_activations: np.ndarray,
    captured_at_s: FloatArray,
    tolerances: Tolerances,
) -> pd.DataFrame:
    """One row per aircraft: the required columns of ``summary.csv`` and more.

    Parameters
    ----------
    t_s : (T,); position_m : (T, N, 3); orientation_rad : (T, N, 3);
    active, saturated : (T, N) bool; guard_activations : (N,);
    captured_at_s : (N,) NaN where never captured.
    """
    ids = [a.id for a in scenario.agents]
    n = len(ids)
    goal = np.array([a.goal_m for a in scenario.agents], dtype=float).reshape(n, 3)
    goal_att = np.array([a.goal_attitude_rad for a in scenario.agents], dtype=float).reshape(n, 2)
    rows = []
    if len(t_s) == 0:
        return pd.DataFrame({"agent": ids})
    pos_err = np.linalg.norm(position_m - goal[None], axis=2)  # (T, N)
    el_err = wrap_angle(orientation_rad[:, :, 1] - goal_att[None, :, 0])
    az_err = wrap_angle(orientation_rad[:, :, 2] - goal_att[None, :, 1])
    near = pos_err <= tolerances.radius_m[None, :]
    aligned = (np.abs(el_err) <= tolerances.angle_rad) & (np.abs(az_err) <= tolerances.angle_rad)
    pairs, dist = pair_distances(position_m)
    both_active = active[:, pairs[:, 0]] & active[:, pairs[:, 1]]
    dist_active = np.where(both_active, dist, np.inf)
    for i, agent_id in enumerate(ids):
        captured = not np.isnan(captured_at_s[i])
        if captured:
            k_cap = min(int(np.searchsorted(t_s, captured_at_s[i])), len(t_s) - 1)
            t_cap = float(captured_at_s[i])
            k_reach, k_settle = k_cap, k_cap
            t_reach, t_settle = t_cap, t_cap
        else:
            k_reach = first_of_final_run(near[:, i])
            k_settle = first_of_final_run(near[:, i] & aligned[:, i])
            t_reach = float(t_s[k_reach]) if k_reach >= 0 else float("nan")
            t_settle = float(t_s[k_settle]) if k_settle >= 0 else float("nan")
        k_final = k_cap if captured else len(t_s) - 1
        involved = (pairs[:, 0] == i) | (pairs[:, 1] == i)
        min_sep = float(np.min(dist_active[:, involved])) if np.any(involved) else float("inf")
        step = np.linalg.norm(np.diff(position_m[:, i, :], axis=0), axis=1)
        moving = active[1:, i] | active[:-1, i]
        rows.append(
            {
                "agent": agent_id,
                "arrived": bool(k_settle >= 0),
                "arrival_time_s": t_settle,
                "reached_goal": bool(k_reach >= 0),
                "reach_time_s": t_reach,
                "settled": bool(k_settle >= 0),
                "settle_time_s": t_settle,
                "final_position_error_m": float(pos_err[k_final, i]),
                "final_elevation_error_rad": float(el_err[k_final, i]),
                "final_azimuth_error_rad": float(az_err[k_final, i]),
                "min_separation_m": min_sep,
                "path_length_m": float(np.sum(step[moving])),
                "guard_activations": int(guard_activations[i]),
                "saturated_fraction": float(np.mean(saturated[:, i])),
                "left_workspace": bool(
                    np.any(np.linalg.norm(position_m[:, i, :], axis=1) >= scenario.world.radius_m)
                ),
            }
        )
    return pd.DataFrame(rows)


def summarise_pairs(
    scenario: Scenario, t_s: FloatArray, position_m: FloatArray, active: np.ndarray
) -> pd.DataFrame:
    """One row per pair: ``agent_a, agent_b, min_distance_m, time_of_min_s, clearance_m, violated``.

    Distances count only while both aircraft are in the encounter.
    """
    ids = [a.id for a in scenario.agents]
    radius = np.array([a.radius_m for a in scenario.agents], dtype=float)
    columns = ["agent_a", "agent_b", "min_distance_m", "time_of_min_s", "clearance_m", "violated"]
    if len(ids) < 2 or len(t_s) == 0:
        return pd.DataFrame(columns=columns)
    pairs, dist = pair_distances(position_m)
    both = active[:, pairs[:, 0]] & active[:, pairs[:, 1]]
    dist = np.where(both, dist, np.inf)
    k_min = np.argmin(dist, axis=0)
    rows = []
    for p, (a, b) in enumerate(pairs):
        clearance = float(radius[a] + radius[b])
        d_min = float(dist[k_min[p], p])
        rows.append(
            {
                "agent_a": ids[a],
                "agent_b": ids[b],
                "min_distance_m": d_min,
                "time_of_min_s": float(t_s[k_min[p]]) if np.isfinite(d_min) else float("nan"),
                "clearance_m": clearance,
                "violated": bool(d_min < clearance),
            }
        )
    return pd.DataFrame(rows, columns=columns)


def separation_events(
    scenario: Scenario, t_s: FloatArray, position_m: FloatArray, active: np.ndarray
) -> list[tuple[float, str, str, str]]:
    """Starts of every loss of clearance and every exit from the workspace.

    Returns
    -------
    list of (t_s, agent, kind, detail)
    """
    ids = [a.id for a in scenario.agents]
    radius = np.array([a.radius_m for a in scenario.agents], dtype=float)
    events: list[tuple[float, str, str, str]] = []
    if len(t_s) == 0:
        return events
    pairs, dist = pair_distances(position_m)
    for p, (a, b) in enumerate(pairs):
        clearance = radius[a] + radius[b]
        inside = (dist[:, p] < clearance) & active[:, a] & active[:, b]
        starts = np.flatnonzero(inside & ~np.concatenate([[False], inside[:-1]]))
        for k in starts:
            events.append(
                (
                    float(t_s[k]),
                    ids[a],
                    "loss_of_clearance",
                    f"{ids[a]}-{ids[b]} at {dist[k, p]:.4g} m < clearance {clearance:.4g} m",
                )
            )
    norm = np.linalg.norm(position_m, axis=2)
    for i, agent_id in enumerate(ids):
        out = (norm[:, i] >= scenario.world.radius_m) & active[:, i]
        starts = np.flatnonzero(out & ~np.concatenate([[False], out[:-1]]))
        for k in starts:
            events.append((float(t_s[k]), agent_id, "left_workspace", f"|q| = {norm[k, i]:.4g} m"))
    return events
