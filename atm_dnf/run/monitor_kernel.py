"""The per-planner-tick update of the run's monitors, as one compiled call.

Where it sits: :class:`atm_dnf.run.simulation._MonitorAccumulator` calls
:func:`planner_tick_counts` at every planner tick instead of some twenty numpy
calls on (N,) arrays; it keeps the float reductions (V) in numpy, so the results
are the same bit for bit. Counters are rows of one (8, N) int64 table
(:data:`INT_ROWS`), the guard-episode times rows of one (2, N) float table
(:data:`FLOAT_ROWS`), so the call takes few arguments.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from atm_dnf.state import BoolArray, FloatArray

#: Rows of the int64 counter table, shape (8, N).
INT_ROWS = (
    "active_ticks",
    "guard_ticks",
    "crossings",
    "run_len",
    "chatter_episodes",
    "last_cross",
    "guard_ep_ticks",
    "guard_last_k",
)
#: Rows of the float table, shape (2, N) [s] (NaN: no open guard episode).
FLOAT_ROWS = ("guard_start", "guard_last_t")

#: Bits of :func:`planner_tick_counts`' result.
GUARD_ANY, CROSSING_ANY, EPISODE_ENDED = 1, 2, 4


@njit(cache=True)
def planner_tick_counts(
    k: int,
    t: float,
    active: BoolArray,
    guard: BoolArray,
    position_m: FloatArray,
    goal_m: FloatArray,
    goal_dir: FloatArray,
    sign: BoolArray,
    has_sign: bool,
    ints: np.ndarray,
    floats: FloatArray,
    u: FloatArray,
    speed_lo: FloatArray,
    speed_hi: FloatArray,
    has_bounds: bool,
    clamped: BoolArray,
    ending: BoolArray,
    gap_ticks: int,
    min_crossings: int,
) -> int:
    """Update the counters of planner tick ``k`` at ``t`` [s] in place.

    Parameters
    ----------
    active, guard : ndarray of bool, shape (N,)
        Active aircraft; speed guard clipped u (and active).
    position_m, goal_m, goal_dir : ndarray, shape (N, 3)
        Positions and goals (NED [m]), goal directions J(goal attitude).
    sign : ndarray of bool, shape (N,)
        sgn(p_i) >= 0 of the previous tick (``has_sign`` False at the first); replaced.
    ints, floats : ndarray, shapes (8, N) and (2, N)
        :data:`INT_ROWS` and :data:`FLOAT_ROWS`.
    u, speed_lo, speed_hi : ndarray, shape (N,)
        Held speed command and the envelope's speed bounds [m/s] (``has_bounds``).
    clamped : ndarray of bool, shape (N,)
        Set to: u on a speed bound (active aircraft), if ``has_bounds``.
    ending : ndarray of bool, shape (N,)
        Set to: the aircraft's guard episode ended at this tick.
    gap_ticks, min_crossings : int
        Crossings (or guard ticks) at most ``gap_ticks`` apart are one episode;
        ``min_crossings`` crossings make a chattering episode.

    Returns
    -------
    int
        Bits :data:`GUARD_ANY`, :data:`CROSSING_ANY`, :data:`EPISODE_ENDED`.
    """
    flags = 0
    for i in range(active.shape[0]):
        on, g = active[i], guard[i]
        ints[0, i] += on
        ints[1, i] += g
        if g:
            flags |= GUARD_ANY
        p = (
            (position_m[i, 0] - goal_m[i, 0]) * goal_dir[i, 0]
            + (position_m[i, 1] - goal_m[i, 1]) * goal_dir[i, 1]
            + (position_m[i, 2] - goal_m[i, 2]) * goal_dir[i, 2]
        )
        s = p >= 0.0
        if has_sign and on and s != sign[i]:
            flags |= CROSSING_ANY
            ints[2, i] += 1
            if k - ints[5, i] <= gap_ticks:
                ints[3, i] += 1
            else:
                ints[3, i] = 1
            if ints[3, i] == min_crossings:
                ints[4, i] += 1
            ints[5, i] = k
        sign[i] = s
        if has_bounds:
            clamped[i] = on and (u[i] <= speed_lo[i] or u[i] >= speed_hi[i])
        # guard episodes: guard ticks at most gap_ticks apart are one
        if g:
            if np.isnan(floats[0, i]):
                floats[0, i] = t
                ints[6, i] = 0
            ints[6, i] += 1
            ints[7, i] = k
            floats[1, i] = t
        ending[i] = (not g) and (not np.isnan(floats[0, i])) and (k - ints[7, i] > gap_ticks)
        if ending[i]:
            flags |= EPISODE_ENDED
    return flags


@njit(cache=True)
def stale_track_counts(
    age_s: FloatArray, valid: BoolArray, active: BoolArray, age_limit_s: float, stale: np.ndarray
) -> None:
    """Count the active aircraft with a stale or missing fleet neighbour track, in place.

    Parameters
    ----------
    age_s : ndarray, shape (N, N + G)
        Track ages [s] (only the N fleet columns are read).
    valid : ndarray of bool, shape (N, N + G)
        Usable tracks.
    active : ndarray of bool, shape (N,)
        Active aircraft (receivers and neighbours).
    age_limit_s : float
        A track older than this is stale [s] (one planner period plus slack).
    stale : ndarray of int64, shape (N,)
        Incremented for every active i with some active j != i whose track at
        i is invalid or older than ``age_limit_s``.
    """
    n = active.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        for j in range(n):
            if j != i and active[j] and (not valid[i, j] or age_s[i, j] > age_limit_s):
                stale[i] += 1
                break
