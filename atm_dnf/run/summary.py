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

Pairs at scale: up to :data:`ALL_PAIRS_MAX_AGENTS` aircraft every pair is
evaluated (``pairs.csv`` lists all N (N - 1) / 2); beyond, only the pairs whose
centres came within :data:`PAIR_REACH_CLEARANCES` times their clearance at some
log sample while both were in the encounter (found with a
:class:`scipy.spatial.cKDTree` per sample). Every loss of clearance lies
inside that distance, so ``violated`` pairs, ``events.csv`` and
``min_separation_m`` (the nearest neighbour per sample) stay exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from atm_dnf.scenario.memory import ALL_PAIRS_MAX_AGENTS
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import FloatArray, wrap_angle

# Up to ALL_PAIRS_MAX_AGENTS aircraft, pairs.csv and the pair metrics cover every pair
# (declared with the memory estimate that depends on it).

PAIR_REACH_CLEARANCES = 10.0
"""Beyond :data:`ALL_PAIRS_MAX_AGENTS`, a pair is listed when its centre distance
came within this many clearances (r_a + r_b) at a log sample, both active."""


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
        is ``np.triu_indices(N, k=1)``: its sums, for every sample at once
        (bit-identical to ``pdist``, tested; one ``pdist`` call per sample cost
        about a third of writing a pairwise run folder).
    """
    n = position_m.shape[1]
    a, b = np.triu_indices(n, k=1)
    return np.stack([a, b], axis=1), distances_of_pairs(position_m, a, b)


def distances_of_pairs(position_m: FloatArray, a: np.ndarray, b: np.ndarray) -> FloatArray:
    """|q_a - q_b| [m] of pairs (a[p], b[p]) at every sample, summed as :func:`pdist` sums.

    Parameters
    ----------
    position_m : ndarray, shape (T, N, 3); a, b : ndarray of int, shape (P,)

    Returns
    -------
    ndarray, shape (T, P)
    """
    d = position_m[:, a] - position_m[:, b]
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def _centre_distance(position_m: FloatArray, a: np.ndarray, b: np.ndarray) -> FloatArray:
    """|q_a - q_b| [m] of pairs (a[p], b[p]) at one sample, summed as :func:`pdist` sums.

    Parameters
    ----------
    position_m : ndarray, shape (N, 3); a, b : ndarray of int, shape (P,)

    Returns
    -------
    ndarray, shape (P,)
    """
    d = position_m[a] - position_m[b]
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


def _present(position_m: FloatArray, active: np.ndarray) -> np.ndarray:
    """Indices of the aircraft in the encounter at one sample (active, finite position)."""
    return np.flatnonzero(active & np.all(np.isfinite(position_m), axis=1))


@dataclass(frozen=True)
class NearPairSamples:
    """Every (pair, log sample) at which a pair was within reach, both aircraft active.

    ``a < b`` are aircraft indices, ``k`` the log sample index and ``distance_m``
    the centre distance, all shape (M,), sorted by (a, b, k).
    """

    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    distance_m: FloatArray


def near_pair_samples(
    position_m: FloatArray, active: np.ndarray, radius_m: FloatArray, reach_clearances: float
) -> NearPairSamples:
    """The samples at which pairs came within ``reach_clearances`` x (r_a + r_b).

    One :class:`scipy.spatial.cKDTree` per log sample finds the candidates
    within ``reach_clearances`` x twice the largest radius; each candidate's
    distance is then computed as :func:`pair_distances` computes it and kept
    when within its own pair's reach.

    Parameters
    ----------
    position_m : ndarray, shape (T, N, 3)
    active : ndarray of bool, shape (T, N)
    radius_m : ndarray, shape (N,)
        Protected radii; a pair's clearance is r_a + r_b.
    reach_clearances : float
        The stated distance, in clearances (:data:`PAIR_REACH_CLEARANCES`).
    """
    t_count = position_m.shape[0]
    query_m = reach_clearances * 2.0 * float(np.max(radius_m, initial=0.0)) * (1.0 + 1e-9)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, FloatArray]] = []
    for k in range(t_count):
        present = _present(position_m[k], active[k])
        if len(present) < 2:
            continue
        found = cKDTree(position_m[k, present]).query_pairs(query_m, output_type="ndarray")
        a = np.minimum(present[found[:, 0]], present[found[:, 1]])
        b = np.maximum(present[found[:, 0]], present[found[:, 1]])
        dist = _centre_distance(position_m[k], a, b)
        keep = dist <= reach_clearances * (radius_m[a] + radius_m[b])
        parts.append((a[keep], b[keep], np.full(int(keep.sum()), k), dist[keep]))
    if not parts:
        empty = np.empty(0, dtype=np.intp)
        return NearPairSamples(empty, empty, empty, np.empty(0))
    cat_a, cat_b, cat_k, cat_d = (np.concatenate(c) for c in zip(*parts, strict=True))
    order = np.lexsort((cat_k, cat_b, cat_a))
    return NearPairSamples(cat_a[order], cat_b[order], cat_k[order], cat_d[order])


def min_separation(
    position_m: FloatArray, active: np.ndarray, *, all_pairs_max_agents: int = ALL_PAIRS_MAX_AGENTS
) -> FloatArray:
    """Each aircraft's smallest centre distance to another while both are active.

    Up to ``all_pairs_max_agents`` aircraft, the minimum over every pair of
    :func:`pair_distances`; beyond, the nearest neighbour per log sample (a
    :class:`scipy.spatial.cKDTree`), which is the same minimum.

    Parameters
    ----------
    position_m : ndarray, shape (T, N, 3); active : ndarray of bool, shape (T, N)

    Returns
    -------
    ndarray, shape (N,)
        [m]; inf for an aircraft that never shared the encounter with another.
    """
    t_count, n = position_m.shape[:2]
    best = np.full(n, np.inf)
    if n <= all_pairs_max_agents:
        pairs, dist = pair_distances(position_m)
        both = active[:, pairs[:, 0]] & active[:, pairs[:, 1]]
        pair_min = np.min(np.where(both, dist, np.inf), axis=0, initial=np.inf)
        np.minimum.at(best, pairs[:, 0], pair_min)
        np.minimum.at(best, pairs[:, 1], pair_min)
        return best
    for k in range(t_count):
        present = _present(position_m[k], active[k])
        if len(present) < 2:
            continue
        _, nearest = cKDTree(position_m[k, present]).query(position_m[k, present], k=2)
        dist = _centre_distance(position_m[k], present, present[nearest[:, 1]])
        best[present] = np.minimum(best[present], dist)
    return best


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
    min_separation_m = min_separation(position_m, active)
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
        min_sep = float(min_separation_m[i])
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
    scenario: Scenario,
    t_s: FloatArray,
    position_m: FloatArray,
    active: np.ndarray,
    *,
    all_pairs_max_agents: int = ALL_PAIRS_MAX_AGENTS,
    reach_clearances: float = PAIR_REACH_CLEARANCES,
) -> pd.DataFrame:
    """One row per pair: ``agent_a, agent_b, min_distance_m, time_of_min_s, clearance_m, violated``.

    Distances count only while both aircraft are in the encounter. Up to
    ``all_pairs_max_agents`` aircraft every pair has a row; beyond, the pairs
    that came within ``reach_clearances`` clearances (module docstring), in
    the same order.
    """
    ids = [a.id for a in scenario.agents]
    radius = np.array([a.radius_m for a in scenario.agents], dtype=float)
    columns = ["agent_a", "agent_b", "min_distance_m", "time_of_min_s", "clearance_m", "violated"]
    if len(ids) < 2 or len(t_s) == 0:
        return pd.DataFrame(columns=columns)
    if len(ids) <= all_pairs_max_agents:
        pairs, dist = pair_distances(position_m)
        both = active[:, pairs[:, 0]] & active[:, pairs[:, 1]]
        dist = np.where(both, dist, np.inf)
        k_min = np.argmin(dist, axis=0)
        d_min = dist[k_min, np.arange(len(pairs))]
    else:  # pairs at scale: the first sample of each near pair's smallest distance
        near = near_pair_samples(position_m, active, radius, reach_clearances)
        order = np.lexsort((near.k, near.distance_m, near.b, near.a))
        a, b, k, d = near.a[order], near.b[order], near.k[order], near.distance_m[order]
        first = np.flatnonzero(np.r_[True, (a[1:] != a[:-1]) | (b[1:] != b[:-1])][: len(a)])
        pairs, k_min, d_min = np.stack([a[first], b[first]], axis=1), k[first], d[first]
    agent = np.array(ids, dtype=object)
    clearance_m = radius[pairs[:, 0]] + radius[pairs[:, 1]]
    frame = {
        "agent_a": agent[pairs[:, 0]],
        "agent_b": agent[pairs[:, 1]],
        "min_distance_m": d_min,
        "time_of_min_s": np.where(np.isfinite(d_min), t_s[k_min], np.nan),
        "clearance_m": clearance_m,
        "violated": d_min < clearance_m,
    }
    return pd.DataFrame(frame, columns=columns)


def separation_events(
    scenario: Scenario,
    t_s: FloatArray,
    position_m: FloatArray,
    active: np.ndarray,
    *,
    all_pairs_max_agents: int = ALL_PAIRS_MAX_AGENTS,
) -> list[tuple[float, str, str, str]]:
    """Starts of every loss of clearance and every exit from the workspace.

    Beyond ``all_pairs_max_agents`` aircraft only the pairs that came within
    one clearance are examined (a loss of clearance needs no more), with the
    same events in the same order.

    Returns
    -------
    list of (t_s, agent, kind, detail)
    """
    ids = [a.id for a in scenario.agents]
    radius = np.array([a.radius_m for a in scenario.agents], dtype=float)
    events: list[tuple[float, str, str, str]] = []
    if len(t_s) == 0:
        return events

    def lost(k: int, a: int, b: int, d: float, clearance: float) -> None:
        events.append(
            (
                float(t_s[k]),
                ids[a],
                "loss_of_clearance",
                f"{ids[a]}-{ids[b]} at {d:.4g} m < clearance {clearance:.4g} m",
            )
        )

    if len(ids) <= all_pairs_max_agents:
        pairs, dist = pair_distances(position_m)
        for p, (a, b) in enumerate(pairs):
            clearance = radius[a] + radius[b]
            inside = (dist[:, p] < clearance) & active[:, a] & active[:, b]
            starts = np.flatnonzero(inside & ~np.concatenate([[False], inside[:-1]]))
            for k in starts:
                lost(int(k), int(a), int(b), float(dist[k, p]), clearance)
    elif len(ids) >= 2:  # pairs at scale: the samples within one clearance, by pair and time
        near = near_pair_samples(position_m, active, radius, 1.0)
        clearance_m = radius[near.a] + radius[near.b]
        inside = near.distance_m < clearance_m
        a, b, k, d, c = (x[inside] for x in (near.a, near.b, near.k, near.distance_m, clearance_m))
        run_start = np.r_[True, (a[1:] != a[:-1]) | (b[1:] != b[:-1]) | (k[1:] != k[:-1] + 1)]
        for j in np.flatnonzero(run_start[: len(a)]):
            lost(int(k[j]), int(a[j]), int(b[j]), float(d[j]), float(c[j]))
    norm = np.linalg.norm(position_m, axis=2)
    for i, agent_id in enumerate(ids):
        out = (norm[:, i] >= scenario.world.radius_m) & active[:, i]
        starts = np.flatnonzero(out & ~np.concatenate([[False], out[:-1]]))
        for k in starts:
            events.append((float(t_s[k]), agent_id, "left_workspace", f"|q| = {norm[k, i]:.4g} m"))
    return events
