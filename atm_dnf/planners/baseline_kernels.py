"""The compiled baselines: "none" and the Modified Voltage Potential, one agent at a time.

numba ``@njit(cache=True)`` kernels of the laws documented in
:mod:`atm_dnf.planners.baselines`, written as a loop over the agents and,
for MVP, a loop over each agent's CSR neighbour list (the conflicts are
summed neighbour by neighbour, as BlueSky's ``dv1 -= dv_mvp``). The numpy
functions of :mod:`atm_dnf.planners.baselines` are their test oracle
(``tests/test_baselines.py``). ``NUMBA_DISABLE_JIT=1`` runs them as Python.

Parameters travel in one float64 array ``bp`` (the ``B_*`` indices).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from atm_dnf.planners.dnf.kernels import unit_vector, wrap

B_K_PHI1 = 0  # angle tracking gains [1/s]
B_K_PHI2 = 1
B_K_PHI3 = 2
B_CRUISE = 3  # speed of an aircraft at rest [m/s]
B_APPROACH_GAIN = 4  # u <= gain x distance to the goal [1/s]
B_FLYABLE = 5  # 1.0: flyable policy
B_MVP = 6  # 1.0: add the MVP resolution ("mvp"), 0.0: straight to the goal ("none")
B_LOOKAHEAD = 7  # MVP look-ahead [s]
B_RESOLUTION_FACTOR = 8  # BlueSky's resofach / resofacv
B_RPZ = 9  # protected radius [m] (NaN: r_i + r_j)
B_HPZ = 10  # protected half-height [m] (NaN: r_i + r_j)
B_VERTICAL = 11  # 1.0: vertical MVP component
B_LEAD = 12  # aim point behind the goal, fraction of the distance
B_G = 13  # standard gravity [m/s^2]
N_BASELINE_PARAMS = 14

TCPA_FLOOR_S = 1e-6  # [s] keeps MVP's 1/|t_cpa| finite during an intrusion
HEAD_ON_FRACTION = 1e-3  # BlueSky's 10 m head-on floor relative to its 5 NM zone


@njit(cache=True)
def _sign(x: float) -> float:
    """numpy's sign: -1, 0 or 1."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True)
def mvp_push(
    i: int,
    position: np.ndarray,
    radius: np.ndarray,
    indptr: np.ndarray,
    nbr_q: np.ndarray,
    nbr_r: np.ndarray,
    nbr_v: np.ndarray,
    v_own: np.ndarray,
    bp: np.ndarray,
    out: np.ndarray,
) -> None:
    """Agent i's summed MVP resolution velocity, NED [m/s], into ``out`` (3,).

    For each neighbour: state-based conflict detection (horizontal closest
    approach inside R, vertical overlap inside H, entry within the
    look-ahead), then BlueSky's MVP push of the closest-approach point out to
    ``resolution_factor * R`` (erratum correction, head-on rule) and,
    optionally, its halved vertical component.
    """
    lookahead, factor = bp[B_LOOKAHEAD], bp[B_RESOLUTION_FACTOR]
    vertical = bp[B_VERTICAL] == 1.0
    sum_n = 0.0
    sum_e = 0.0
    sum_u = 0.0
    for ent in range(indptr[i], indptr[i + 1]):
        clearance = radius[i] + nbr_r[ent]
        rpz = clearance if math.isnan(bp[B_RPZ]) else bp[B_RPZ]
        hpz = clearance if math.isnan(bp[B_HPZ]) else bp[B_HPZ]
        d0 = nbr_q[ent, 0] - position[i, 0]
        d1 = nbr_q[ent, 1] - position[i, 1]
        d2 = nbr_q[ent, 2] - position[i, 2]
        w0 = nbr_v[ent, 0] - v_own[0]
        w1 = nbr_v[ent, 1] - v_own[1]
        w2 = nbr_v[ent, 2] - v_own[2]
        # --- horizontal closest point of approach ---
        dist2 = d0 * d0 + d1 * d1
        dist = math.sqrt(dist2)
        vrel2 = w0 * w0 + w1 * w1
        if vrel2 > 0.0:
            tcpa = -(d0 * w0 + d1 * w1) / vrel2
            dcpa2 = abs(dist2 - tcpa * tcpa * vrel2)
            half_in = math.sqrt(max(0.0, rpz * rpz - dcpa2)) / math.sqrt(vrel2)
            t_in_h, t_out_h = tcpa - half_in, tcpa + half_in
        else:
            tcpa = 0.0
            dcpa2 = dist2
            t_in_h, t_out_h = -math.inf, math.inf
        if not dcpa2 < rpz * rpz:
            continue
        # --- vertical crossing ---
        up_rel = -d2  # intruder height above own [m]
        vs_rel = -w2  # intruder climb rate relative to own [m/s]
        moving_v = abs(vs_rel) > 0.0
        if moving_v:
            t_a = (up_rel - hpz) / -vs_rel
            t_b = (up_rel + hpz) / -vs_rel
            t_in_v, t_out_v = min(t_a, t_b), max(t_a, t_b)
        elif abs(up_rel) < hpz:
            t_in_v, t_out_v = -math.inf, math.inf
        else:
            t_in_v, t_out_v = math.inf, -math.inf
        t_in = max(t_in_h, t_in_v)
        t_out = min(t_out_h, t_out_v)
        if not (t_in <= t_out and t_out > 0.0 and t_in < lookahead):
            continue
        # --- MVP horizontal resolution ---
        r_res = factor * rpz
        c0 = d0 + w0 * tcpa
        c1 = d1 + w1 * tcpa
        dabs = math.sqrt(c0 * c0 + c1 * c1)
        intrusion = r_res - dabs
        floor = HEAD_ON_FRACTION * rpz
        dist_safe = dist if dist > 0.0 else 1.0
        if dabs <= floor:  # head-on: sideways, perpendicular to the line of sight
            c0 = -d1 / dist_safe * floor
            c1 = d0 / dist_safe * floor
            dabs = floor
        outside = r_res < dist and dabs < dist
        ratio_r = min(max(r_res / dist_safe, -1.0), 1.0)
        ratio_d = min(max(dabs / dist_safe, -1.0), 1.0)
        erratum = math.cos(math.asin(ratio_r) - math.asin(ratio_d))
        if not (outside and erratum > 0.0):
            erratum = 1.0
        push = r_res / erratum - dabs if outside else intrusion
        abs_t = max(abs(tcpa), TCPA_FLOOR_S)
        scale = push / (abs_t * dabs)
        sum_n += scale * c0
        sum_e += scale * c1
        if vertical:
            h_res = factor * hpz
            t_los = max(t_in, TCPA_FLOOR_S)
            if moving_v:
                t_solve = abs(up_rel / vs_rel)
                i_v = h_res
            else:
                t_solve = t_los
                i_v = h_res - abs(up_rel)
            if t_solve > lookahead:
                t_solve = t_los
                i_v = h_res
            t_solve = max(t_solve, TCPA_FLOOR_S)
            if up_rel != 0.0:
                away = _sign(up_rel)
            elif d0 != 0.0:
                away = _sign(d0)
            else:
                away = _sign(d1)
            direction = -_sign(vs_rel) if moving_v else away
            sum_u += 0.5 * (i_v / t_solve) * direction  # halved: both aircraft resolve
    # own resolution is minus the sum of the pushes (BlueSky: dv1 -= dv_mvp); up -> NED down
    out[0] = -sum_n
    out[1] = -sum_e
    out[2] = sum_u


@njit(cache=True)
def baseline_kernel(
    position: np.ndarray,
    orientation: np.ndarray,
    speed: np.ndarray,
    radius: np.ndarray,
    goal: np.ndarray,
    goal_attitude: np.ndarray,
    indptr: np.ndarray,
    nbr_q: np.ndarray,
    nbr_r: np.ndarray,
    nbr_v: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    bp: np.ndarray,
    u_out: np.ndarray,
    omega_out: np.ndarray,
) -> None:
    """Commands of the "none" or "mvp" resolver for M agents (laws of ``baselines.py``).

    Parameters
    ----------
    position, goal : ndarray, shape (M, 3)
        Own position and goal, NED [m].
    orientation : ndarray, shape (M, 3)
        Own (bank, elevation, azimuth) [rad].
    speed, radius : ndarray, shape (M,)
        Own speed [m/s] and protected radius [m].
    goal_attitude : ndarray, shape (M, 2)
        Goal (elevation, azimuth) [rad].
    indptr, nbr_q, nbr_r, nbr_v
        CSR neighbour lists: positions [m], radii [m], velocities [m/s].
    lo, hi : ndarray, shape (M,)
        Speed envelope [m/s] (NaN: none), flyable policy.
    bp : ndarray
        Parameters (the ``B_*`` indices).
    u_out : ndarray, shape (M,)
        Out: forward speed [m/s].
    omega_out : ndarray, shape (M, 3)
        Out: (bank, elevation, azimuth) rates [rad/s].
    """
    flyable = bp[B_FLYABLE] == 1.0
    use_mvp = bp[B_MVP] == 1.0
    lead, k = bp[B_LEAD], bp[B_APPROACH_GAIN]
    vectors = np.empty((4, 3))
    j_goal, forward, nominal, resolution = vectors[0], vectors[1], vectors[2], vectors[3]
    for i in range(position.shape[0]):
        el, az = orientation[i, 1], orientation[i, 2]
        d0 = goal[i, 0] - position[i, 0]
        d1 = goal[i, 1] - position[i, 1]
        d2 = goal[i, 2] - position[i, 2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        # --- speed: own speed (cruise at rest), at most gain x distance near the goal ---
        s = abs(speed[i])
        if not s > 0.0:
            s = bp[B_CRUISE]
        if flyable:
            u = min(s, k * dist)
            lo_i = lo[i] if math.isfinite(lo[i]) else 0.0
            hi_i = hi[i] if math.isfinite(hi[i]) else math.inf
            u = min(max(u, lo_i), hi_i)
        else:
            unit_vector(el, az, forward)
            along = forward[0] * d0 + forward[1] * d1 + forward[2] * d2
            u = min(max(k * along, -s), s)
        # --- route: aim behind the goal on its heading, the heading itself near it ---
        unit_vector(goal_attitude[i, 0], goal_attitude[i, 1], j_goal)
        a0 = d0 - lead * dist * j_goal[0]
        a1 = d1 - lead * dist * j_goal[1]
        a2 = d2 - lead * dist * j_goal[2]
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if n > 0.0:
            a0, a1, a2 = a0 / n, a1 / n, a2 / n
        w = min(max(dist / (2.0 * radius[i]), 0.0), 1.0)
        m0 = w * a0 + (1.0 - w) * j_goal[0]
        m1 = w * a1 + (1.0 - w) * j_goal[1]
        m2 = w * a2 + (1.0 - w) * j_goal[2]
        mn = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if mn > 1e-9:
            t0, t1, t2 = m0 / mn, m1 / mn, m2 / mn
        else:
            t0, t1, t2 = j_goal[0], j_goal[1], j_goal[2]
        if use_mvp:  # nominal velocity plus the resolution; fly its direction
            nominal[0], nominal[1], nominal[2] = abs(u) * t0, abs(u) * t1, abs(u) * t2
            mvp_push(i, position, radius, indptr, nbr_q, nbr_r, nbr_v, nominal, bp, resolution)
            v0 = nominal[0] + resolution[0]
            v1 = nominal[1] + resolution[1]
            v2 = nominal[2] + resolution[2]
            vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            if vn > 0.0:
                t0, t1, t2 = v0 / vn, v1 / vn, v2 / vn
        # --- first-order tracking of the direction, coordinated-turn bank ---
        horizontal = math.hypot(t0, t1)
        el_ref = math.atan2(-t2, horizontal)
        az_ref = math.atan2(t1, t0) if horizontal > 0.0 else az
        w_el = -bp[B_K_PHI2] * wrap(el - el_ref)
        w_az = -bp[B_K_PHI3] * wrap(az - az_ref)
        bank_ref = math.atan(u * math.cos(el) * w_az / bp[B_G])
        omega_out[i, 0] = -bp[B_K_PHI1] * wrap(orientation[i, 0] - bank_ref)
        omega_out[i, 1] = w_el
        omega_out[i, 2] = w_az
        u_out[i] = u
