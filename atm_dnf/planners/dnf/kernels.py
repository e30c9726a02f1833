"""The compiled DNF core: Phi_i, its gradients and the law (3)-(5), one agent at a time.

Every function here is a numba ``@njit(cache=True)`` kernel written as a loop
over the agents and, inside, a loop over each agent's neighbour list, so that
the code reads like the sums of the paper (equation numbers in the comments
refer to Roussos, Dimarogonas and Kyriakopoulos; ``docs/dnf-math.md`` states
every formula and marks the extensions). ``NUMBA_DISABLE_JIT=1`` runs the same
code as plain Python (slowly), for debugging and coverage.

Neighbour lists are CSR-style: agent i's neighbours are the entries
``indptr[i]:indptr[i + 1]`` of the per-entry arrays (positions, radii,
velocities). Every listed neighbour is a usable track; there are no invalid
slots.

Parameters travel as two small arrays, so that one compiled specialisation
serves every variant of the scenario schema:

* ``fp`` (float64): see the ``F_*`` indices below;
* ``ip`` (int64): see the ``I_*`` indices below, followed (relations form)
  by the relation tables of :func:`relation_tables`.

The numpy implementation in :mod:`~atm_dnf.planners.dnf.collision`,
:mod:`~atm_dnf.planners.dnf.potential` and :mod:`~atm_dnf.planners.dnf.control`
is the test oracle of these kernels (``tests/test_dnf_kernels.py``).

No kernel is recursive: a recursive ``@njit`` function loaded from numba
0.68.1's cache crashed the interpreter, so every sum is a loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- indices of the float parameters fp ---
F_K = 0  # k of eq. (2)
F_EPS_NH = 1  # eps_nh of H_i
F_X = 2  # X of f_i
F_Y = 3  # Y of f_i
F_LAMBDA = 4  # lambda of the relations form
F_H = 5  # h of the relations form
F_SENSING = 6  # normalised sensing radius d_s (<= 0: none)
F_K_U = 7  # k_u of F_i
F_K_Z = 8  # k_z of F_i
F_K_PHI1 = 9  # k_phi1 of (3b)
F_K_PHI2 = 10  # k_phi2 of (3c)
F_K_PHI3 = 11  # k_phi3 of (3c)
F_EPS = 12  # eps of the smoothing (5)
F_U_BOUND = 13  # speed guard [workspace radii / s]
F_SCALE = 14  # 1 / workspace radius [1/m]
F_RADIUS = 15  # workspace radius [m]
F_LOG_X = 16  # log X
N_FLOAT_PARAMS = 17

# --- indices of the integer parameters ip ---
I_RELATIONS = 0  # 0: product form, 1: relations form
I_QUINTIC = 1  # 0: cubic f, 1: quintic f
I_SMOOTH_WORKSPACE = 2  # 0: paper workspace term, 1: smooth
I_MAX_RELATION_NEIGHBOURS = 3  # m of the relations form
I_FORWARD_ONLY = 4  # 1: flyable policy (sgn(p_i) = -1)
I_HAS_BOUNDS = 5  # 1: clamp the flown speed to [lo, hi] in the d/dt phi_nh difference
N_INT_PARAMS = 6
# ip continues with the relation tables (relations form; see table_view):
# offsets (m + 2), masks (T), levels (T) of relation_tables(m), m = ip[I_MAX_RELATION_NEIGHBOURS]

# --- rows of the diagnostics output of plan_kernel, each of shape (M,) ---
D_U = 0  # u_i of (3a) with the guard [workspace radii / s]
D_PHI = 1  # Phi_i
D_V = 2  # V_i of eq. (6)
D_P = 3  # P_i = J_i^T grad Phi_i
D_GUARD = 4  # 1.0 where the speed guard clipped u_i
D_CONTACT = 5  # 1.0 where G_i = 0
D_RATE_EL = 6  # d/dt of the elevation reference [rad/s]
D_RATE_AZ = 7  # d/dt of the azimuth reference [rad/s]
D_HAT_BANK = 8  # smoothed references (bank, elevation, azimuth) [rad]
D_HAT_EL = 9
D_HAT_AZ = 10
N_DIAGNOSTICS = 11

FD_DISPLACEMENT = 1e-6  # [workspace radii] largest displacement of the d/dt phi_nh difference
STEP_SPEED_MARGIN = 5e-5  # [workspace radii] neighbours closer than d_s + this move in the step
P_FLOOR = 1e-12  # |P_i| below this is treated as this, sign kept
TINY = 1e-300  # floor of N_i inside its logarithm
LOG2 = math.log(2.0)
TWO_PI = 2.0 * math.pi


@njit(cache=True)
def wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi] (as :func:`atm_dnf.state.wrap_angle`)."""
    return math.pi - (math.pi - a) % TWO_PI


@njit(cache=True)
def sgn(x: float) -> float:
    """The paper's sign: 1 for x >= 0, -1 otherwise."""
    return 1.0 if x >= 0.0 else -1.0


@njit(cache=True)
def logaddexp(x: float, y: float) -> float:
    """log(exp(x) + exp(y)) without overflow (numpy's formula)."""
    if x == y:
        return x + LOG2
    d = x - y
    if d > 0.0:
        return x + math.log1p(math.exp(-d))
    return y + math.log1p(math.exp(d))


@njit(cache=True)
def smoothstep_weight(rho: float, eps: float) -> float:
    """Weight of phi_nh in (5): (3 rho^2 eps - 2 rho^3) / eps^3 for rho <= eps, else 1."""
    t = min(rho / eps, 1.0)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True)
def blend_angle(phi_nh: float, phi_d: float, rho: float, eps: float) -> float:
    """Smoothed reference of (5), blended on the short arc between phi_d and phi_nh."""
    return wrap(phi_d + smoothstep_weight(rho, eps) * wrap(phi_nh - phi_d))


@njit(cache=True)
def reference_angles(
    gx: float, gy: float, gz: float, s: float, goal_el: float, goal_az: float, eps: float
) -> tuple[float, float]:
    """Smoothed elevation and azimuth references (4a), (4b) and (5) from grad_i Phi_i."""
    rho3 = math.hypot(gx, gy)
    rho2 = math.sqrt(rho3 * rho3 + gz * gz)
    el = blend_angle(math.atan2(-s * gz, rho3), goal_el, rho2, eps)  # (4a)
    az = blend_angle(math.atan2(s * gy, s * gx), goal_az, rho3, eps)  # (4b)
    return el, az


@njit(cache=True)
def f_term(g: float, fp: np.ndarray, quintic: bool) -> tuple[float, float]:
    """f_i(G) and f_i'(G): Y at G = 0, 0 for G >= X (cubic C^1, quintic C^2 at X)."""
    x, y = fp[F_X], fp[F_Y]
    s = min(max(g / x, 0.0), 1.0)
    if quintic:
        return (
            y * (1.0 - 10.0 * s**3 + 15.0 * s**4 - 6.0 * s**5),
            y * (-30.0 * s**2 + 60.0 * s**3 - 30.0 * s**4) / x,
        )
    return y * (1.0 - 3.0 * s**2 + 2.0 * s**3), y * (-6.0 * s + 6.0 * s**2) / x


@njit(cache=True)
def relation_tables(m_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every relation over m = 1..m_max selected neighbours, level by level.

    Relation rows for m neighbours are ``offsets[m]:offsets[m + 1]``, each a
    bit mask of its members (bit t: the t-th nearest neighbour) with its level
    (number of members); within a level, masks follow the lexicographic order
    of ``itertools.combinations``, as in the oracle.

    Returns
    -------
    masks : ndarray of int64, shape (sum_m 2^m - 1,)
    levels : ndarray of int64, same shape
    offsets : ndarray of int64, shape (m_max + 2,)
    """
    total = 0
    for m in range(1, m_max + 1):
        total += (1 << m) - 1
    masks = np.zeros(total, dtype=np.int64)
    levels = np.zeros(total, dtype=np.int64)
    offsets = np.zeros(m_max + 2, dtype=np.int64)
    row = 0
    comb = np.zeros(max(m_max, 1), dtype=np.int64)
    for m in range(1, m_max + 1):
        offsets[m] = row
        for level in range(1, m + 1):
            # combinations(range(m), level) in lexicographic order, iteratively
            for t in range(level):
                comb[t] = t
            while True:
                mask = 0
                for t in range(level):
                    mask |= 1 << comb[t]
                masks[row] = mask
                levels[row] = level
                row += 1
                t = level - 1
                while t >= 0 and comb[t] == m - level + t:
                    t -= 1
                if t < 0:
                    break
                comb[t] += 1
                for u in range(t + 1, level):
                    comb[u] = comb[u - 1] + 1
    offsets[m_max + 1] = row
    return masks, levels, offsets


@njit(cache=True)
def table_view(ip: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (masks, levels, offsets) that follow the parameters in ``ip`` (views, no copy)."""
    m = ip[I_MAX_RELATION_NEIGHBOURS] if ip[I_RELATIONS] == 1 else 0
    start = N_INT_PARAMS
    offsets = ip[start : start + m + 2]
    total = offsets[m + 1]
    masks = ip[start + m + 2 : start + m + 2 + total]
    levels = ip[start + m + 2 + total : start + m + 2 + 2 * total]
    return masks, levels, offsets


@njit(cache=True)
def relations_dlog(
    n: int,
    b: np.ndarray,
    dlog: np.ndarray,
    fp: np.ndarray,
    m_max: int,
    masks: np.ndarray,
    levels: np.ndarray,
    offsets: np.ndarray,
    sel: np.ndarray,
    b_rel: np.ndarray,
    log_b_rel: np.ndarray,
    acc: np.ndarray,
) -> float:
    """log G_i of the relations form and d log G_i / d b_j into ``dlog[:n]``.

    G_i = prod_R g_R over every relation R of the m = min(m_max, n) nearest
    neighbours (smallest b_j, ties by list order), with b_R = sum_{j in R} b_j,
    B_Rc = prod of the other relations of R's level, s_R = B_Rc^(1/h) and
    g_R = b_R + lambda b_R / (b_R + s_R) [lit; docs/dnf-math.md]. Every b_j > 0.
    ``sel``, ``b_rel``, ``log_b_rel``, ``acc`` are scratch buffers.
    """
    lam, h = fp[F_LAMBDA], fp[F_H]
    for j in range(n):
        dlog[j] = 0.0
    m = min(m_max, n)
    if m == 0:
        return 0.0
    # the m nearest neighbours, in increasing b (a stable selection)
    for t in range(m):
        best = -1
        for j in range(n):
            taken = False
            for u in range(t):
                if sel[u] == j:
                    taken = True
                    break
            if not taken and (best < 0 or b[j] < b[best]):
                best = j
        sel[t] = best
    lo, hi = offsets[m], offsets[m + 1]
    for row in range(lo, hi):  # b_R = sum_{j in R} b_j
        total = 0.0
        for t in range(m):
            if masks[row] >> t & 1:
                total += b[sel[t]]
        b_rel[row - lo] = total
        log_b_rel[row - lo] = math.log(total)
    for t in range(m):
        acc[t] = 0.0
    log_g = 0.0
    for row in range(lo, hi):
        r = row - lo
        log_comp = 0.0  # log B_Rc = sum of log b_R' over the other relations of R's level
        for other in range(lo, hi):
            if other != row and levels[other] == levels[row]:
                log_comp += log_b_rel[other - lo]
        s = math.exp(log_comp / h)
        denom = b_rel[r] + s
        g = b_rel[r] + lam * b_rel[r] / denom
        log_g += math.log(g)
        dg_db = (1.0 + lam * s / denom**2) / g  # d log g_R / d b_R
        dg_ds = -(lam * b_rel[r] / denom**2) / g  # d log g_R / d s_R
        for t in range(m):
            # d s_R / d b_t = (s_R / h) sum_{R' != R of R's level, t in R'} 1 / b_R'
            inv_sum = 0.0
            for other in range(lo, hi):
                if other != row and levels[other] == levels[row] and masks[other] >> t & 1:
                    inv_sum += 1.0 / b_rel[other - lo]
            contrib = dg_ds * (s / h) * inv_sum
            if masks[row] >> t & 1:
                contrib += dg_db
            acc[t] += contrib
    for t in range(m):
        dlog[sel[t]] = acc[t]
    return log_g


@njit(cache=True)
def agent_potential(
    i: int,
    qi: np.ndarray,
    r_i: float,
    q_goal: np.ndarray,
    goal_dir: np.ndarray,
    indptr: np.ndarray,
    nbr_q: np.ndarray,
    nbr_r: np.ndarray,
    nbr_v: np.ndarray,
    shift: float,
    fp: np.ndarray,
    ip: np.ndarray,
    tables: tuple[np.ndarray, np.ndarray, np.ndarray],
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray],
    grad: np.ndarray,
) -> tuple[float, bool, bool, float, float, float, float]:
    """Phi_i of eq. (2) and grad_i Phi_i for agent i, neighbours moved by ``shift * v_j``.

    Parameters
    ----------
    i : int
        The agent (its neighbour list is ``indptr[i]:indptr[i + 1]``).
    qi : ndarray, shape (3,)
        Own normalised position (already displaced).
    r_i : float
        Own normalised radius.
    q_goal, goal_dir : ndarray, shape (3,)
        Normalised goal and J(n_i2d).
    indptr : ndarray of int64, shape (M + 1,)
    nbr_q, nbr_v : ndarray, shape (E, 3)
        Neighbour positions [m] and velocities [m/s] (scaled by ``fp[F_SCALE]`` here).
    nbr_r : ndarray, shape (E,)
        Neighbour radii [m].
    shift : float
        Time step h [s] of the neighbours' displacement q_j + h v_j (0: none).
    grad : ndarray, shape (3,)
        Out: grad_i Phi_i (0 on contact).

    Returns
    -------
    phi, contact, outside, gamma, p, nbr_factor, nbr_dot_v
        Phi_i (1 on contact); G_i = 0; beta0_i <= 0; |q_i - q_di|^2;
        p_i = J(n_i2d)^T (q_i - q_di); the factor c_i of
        grad_j Phi_i = c_i grad_j log G_i (0 on contact); and
        sum_j grad_j log G_i^T v_j with normalised velocities, so that
        dPhi_i/dt of (3a) is their product. Rows 2 and 3-5 of ``scratch[0]``
        hold d log G_i / d beta_ij and q_i - q_j of each listed neighbour on
        return.
    """
    scale = fp[F_SCALE]
    k = fp[F_K]
    sensing = fp[F_SENSING]
    start, stop = indptr[i], indptr[i + 1]
    n = stop - start
    work, sel, rel = scratch
    b, db, dlog = work[0], work[1], work[2]
    # --- proximity beta_ij = |q_i - q_j|^2 - (r_i + r_j)^2 and b_ij [lit] ---
    contact = False
    for e in range(n):
        ent = start + e
        beta = 0.0
        for c in range(3):
            qj = nbr_q[ent, c] * scale
            if shift != 0.0 and work[6, e] != 0.0:  # moves along its track in the step
                qj = qj + shift * (nbr_v[ent, c] * scale)
            d = qi[c] - qj
            work[3 + c, e] = d
            beta += d * d
        rr = r_i + nbr_r[ent] * scale
        beta -= rr * rr
        if sensing > 0.0:  # C^2 saturation 1 - (1 - beta/beta_s)^3, 1 beyond d_s [ext]
            beta_s = sensing * sensing - rr * rr
            one_minus = max(1.0 - beta / beta_s, 0.0)
            b[e] = 1.0 - one_minus**3
            db[e] = 3.0 * one_minus**2 / beta_s
        else:
            b[e] = beta
            db[e] = 1.0
        if b[e] <= 0.0:
            contact = True
    # --- log G_i and d log G_i / d beta_ij ---
    log_g = 0.0
    if not contact:
        if ip[I_RELATIONS] == 1:
            masks, levels, offsets = tables
            log_g = relations_dlog(
                n, b, dlog, fp, ip[I_MAX_RELATION_NEIGHBOURS], masks, levels, offsets, sel,
                rel[0], rel[1], rel[2],
            )  # fmt: skip
        else:  # product form G_i = prod_j b_ij
            for e in range(n):
                log_g += math.log(b[e])
                dlog[e] = 1.0 / b[e]
        for e in range(n):
            dlog[e] *= db[e]
    else:
        for e in range(n):
            dlog[e] = 0.0
    # grad_i log G = sum_j 2 dlogG/dbeta_ij (q_i - q_j); sum_j grad_j log G . v_j
    gl0 = 0.0
    gl1 = 0.0
    gl2 = 0.0
    nbr_dot_v = 0.0
    for e in range(n):
        w = 2.0 * dlog[e]
        dx, dy, dz = work[3, e], work[4, e], work[5, e]
        gl0 += w * dx
        gl1 += w * dy
        gl2 += w * dz
        ent = start + e
        nbr_dot_v -= w * (
            dx * (nbr_v[ent, 0] * scale)
            + dy * (nbr_v[ent, 1] * scale)
            + dz * (nbr_v[ent, 2] * scale)
        )
    # --- f_i(G_i) [lit]: only below X ---
    near = log_g < fp[F_LOG_X]
    f = 0.0
    g_df = 0.0  # G f'(G)
    if near:
        g_small = math.exp(min(log_g, 0.0))
        f, df = f_term(g_small, fp, ip[I_QUINTIC] == 1)
        g_df = df * g_small
    # --- gamma_i, p_i, H_i and the workspace term beta0_i [paper] ---
    e0, e1, e2 = qi[0] - q_goal[0], qi[1] - q_goal[1], qi[2] - q_goal[2]
    gamma = e0 * e0 + e1 * e1 + e2 * e2
    p = goal_dir[0] * e0 + goal_dir[1] * e1 + goal_dir[2] * e2
    h_nh = fp[F_EPS_NH] + p * p
    norm_sq = qi[0] * qi[0] + qi[1] * qi[1] + qi[2] * qi[2]
    if ip[I_SMOOTH_WORKSPACE] == 1:  # (1 - r_i)^2 - |q_i|^2 [ext]
        beta0 = (1.0 - r_i) ** 2 - norm_sq
        gb0, gb1, gb2 = -2.0 * qi[0], -2.0 * qi[1], -2.0 * qi[2]
    else:  # 1 - (|q_i| + r_i)^2; gradient 0 at q_i = 0
        norm = math.sqrt(norm_sq)
        reach = norm + r_i
        beta0 = 1.0 - reach * reach
        if norm > 0.0:
            gb0 = -2.0 * reach * (qi[0] / norm)
            gb1 = -2.0 * reach * (qi[1] / norm)
            gb2 = -2.0 * reach * (qi[2] / norm)
        else:
            gb0, gb1, gb2 = 0.0, 0.0, 0.0
    # --- Phi_i = N / (N^k + B)^(1/k), N = gamma + f, B = H G beta0  (2), in logarithms ---
    n_val = gamma + f
    gn0 = 2.0 * e0 + g_df * gl0
    gn1 = 2.0 * e1 + g_df * gl1
    gn2 = 2.0 * e2 + g_df * gl2
    log_n = math.log(max(n_val, TINY))
    log_hg = math.log(h_nh) + log_g
    outside = beta0 <= 0.0  # held at the boundary value: beta0 clamped at 0 [ext]
    if outside:
        beta0 = 0.0
        log_d = k * log_n
    else:
        log_d = logaddexp(k * log_n, log_hg + math.log(beta0))
    log_d_k = log_d / k
    d_inv_k = math.exp(-log_d_k)  # D^(-1/k)
    w = math.exp(min(log_hg - log_d, 700.0))  # H G / D
    b_over_d = w * beta0
    n_k = n_val / k
    # grad Phi = D^(-1/k) [ (B/D) grad N - (N/k) grad B / D ]
    grad_h = 2.0 * p
    gbd0 = w * ((beta0 / h_nh) * (grad_h * goal_dir[0]) + beta0 * gl0 + gb0)
    gbd1 = w * ((beta0 / h_nh) * (grad_h * goal_dir[1]) + beta0 * gl1 + gb1)
    gbd2 = w * ((beta0 / h_nh) * (grad_h * goal_dir[2]) + beta0 * gl2 + gb2)
    if contact:
        grad[0] = 0.0
        grad[1] = 0.0
        grad[2] = 0.0
        return 1.0, True, outside, gamma, p, 0.0, 0.0
    grad[0] = d_inv_k * (b_over_d * gn0 - n_k * gbd0)
    grad[1] = d_inv_k * (b_over_d * gn1 - n_k * gbd1)
    grad[2] = d_inv_k * (b_over_d * gn2 - n_k * gbd2)
    phi = math.exp(log_n - log_d_k) if n_val > 0.0 else 0.0
    # grad_j Phi_i = nbr_factor grad_j log G_i
    nbr_factor = d_inv_k * (b_over_d * g_df - n_k * w * beta0)
    return phi, False, outside, gamma, p, nbr_factor, nbr_dot_v


@njit(cache=True)
def make_scratch(indptr: np.ndarray, ip: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch buffers for the longest neighbour list of ``indptr``.

    Returns ``(work, sel, rel)``: ``work`` (7, L) holds b_ij, db_ij/dbeta_ij,
    d log G_i / d beta_ij, q_i - q_j (three rows) and whether the neighbour
    moves in the d/dt phi_nh difference (1.0 or 0.0) of each listed neighbour;
    ``sel`` (m,) and ``rel`` (3, 2^m - 1) serve the relations form.
    """
    longest = 0
    for i in range(indptr.shape[0] - 1):
        longest = max(longest, indptr[i + 1] - indptr[i])
    m = ip[I_MAX_RELATION_NEIGHBOURS] if ip[I_RELATIONS] == 1 else 0
    return (
        np.empty((7, longest)),
        np.empty(max(m, 1), dtype=np.int64),
        np.empty((3, max((1 << m) - 1, 1))),
    )


@njit(cache=True)
def potential_kernel(
    q: np.ndarray,
    r: np.ndarray,
    q_goal: np.ndarray,
    goal_dir: np.ndarray,
    indptr: np.ndarray,
    nbr_q: np.ndarray,
    nbr_r: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    phi: np.ndarray,
    grad_own: np.ndarray,
    grad_nbr: np.ndarray,
    contact: np.ndarray,
    outside: np.ndarray,
) -> None:
    """Phi_i, grad_i Phi_i and grad_j Phi_i of M agents into the output arrays.

    Inputs in workspace-radius units unless ``fp[F_SCALE]`` says otherwise
    (it multiplies the neighbour data only; ``q``, ``r``, ``q_goal`` are taken as given).
    Outputs: ``phi`` (M,), ``grad_own`` (M, 3), ``grad_nbr`` (E, 3), ``contact``
    and ``outside`` (M,) bool.
    """
    tables = table_view(ip)
    scratch = make_scratch(indptr, ip)
    no_v = np.zeros((nbr_q.shape[0], 3))
    grad = np.empty(3)
    for i in range(q.shape[0]):
        value, touch, out, _, _, factor, _ = agent_potential(
            i, q[i], r[i], q_goal[i], goal_dir[i], indptr, nbr_q, nbr_r, no_v, 0.0, fp, ip,
            tables, scratch, grad,
        )  # fmt: skip
        phi[i] = value
        contact[i] = touch
        outside[i] = out
        grad_own[i, :] = grad
        work = scratch[0]
        start = indptr[i]
        for e in range(indptr[i + 1] - start):  # grad_j log G_i = -2 dlogG/dbeta_ij (q_i - q_j)
            for c in range(3):
                grad_nbr[start + e, c] = factor * (-2.0 * work[2, e] * work[3 + c, e])


@njit(cache=True)
def unit_vector(elevation: float, azimuth: float, out: np.ndarray) -> float:
    """J(n_2) = (cos az cos el, sin az cos el, -sin el) into ``out``; returns cos(elevation)."""
    cos_el = math.cos(elevation)
    out[0] = math.cos(azimuth) * cos_el
    out[1] = math.sin(azimuth) * cos_el
    out[2] = -math.sin(elevation)
    return cos_el


@njit(cache=True)
def plan_kernel(
    position: np.ndarray,
    radius: np.ndarray,
    orientation: np.ndarray,
    goal: np.ndarray,
    goal_attitude: np.ndarray,
    indptr: np.ndarray,
    nbr_q: np.ndarray,
    nbr_r: np.ndarray,
    nbr_v: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    u_out: np.ndarray,
    omega_out: np.ndarray,
    diag: np.ndarray,
) -> None:
    """The control law (3)-(5) for M agents, each from its own row and neighbour list.

    Parameters
    ----------
    position, goal : ndarray, shape (M, 3)
        Own position and goal [m] (multiplied by ``fp[F_SCALE]`` here).
    radius : ndarray, shape (M,)
        Own protected radius [m].
    orientation : ndarray, shape (M, 3)
        Own (bank, elevation, azimuth) [rad].
    goal_attitude : ndarray, shape (M, 2)
        Goal (elevation, azimuth) [rad].
    indptr : ndarray of int64, shape (M + 1,)
        Agent i's neighbours are entries ``indptr[i]:indptr[i + 1]``.
    nbr_q, nbr_v : ndarray, shape (E, 3)
        Neighbour positions [m] and velocities [m/s].
    nbr_r : ndarray, shape (E,)
        Neighbour radii [m].
    lo, hi : ndarray, shape (M,)
        Speed envelope [m/s] (NaN: none, i.e. 0 and infinity); used when
        ``ip[I_HAS_BOUNDS]`` (the ``flyable`` policy): the d/dt phi_nh
        difference follows the clamped speed and the command is clamped.
    fp, ip : ndarray
        Parameters (module docstring).
    u_out : ndarray, shape (M,)
        Out: forward speed command [m/s].
    omega_out : ndarray, shape (M, 3)
        Out: (bank, elevation, azimuth) rates of (3b), (3c) [rad/s].
    diag : ndarray, shape (N_DIAGNOSTICS, M)
        Out: the rows ``D_*`` (module constants).
    """
    scale = fp[F_SCALE]
    eps = fp[F_EPS]
    u_bound = fp[F_U_BOUND]
    k1, k2, k3 = fp[F_K_PHI1], fp[F_K_PHI2], fp[F_K_PHI3]
    forward_only = ip[I_FORWARD_ONLY] == 1
    has_bounds = ip[I_HAS_BOUNDS] == 1
    radius_m = fp[F_RADIUS]
    tables = table_view(ip)
    scratch = make_scratch(indptr, ip)
    vectors = np.empty((7, 3))
    qi, qd, q_goal, goal_dir = vectors[0], vectors[1], vectors[2], vectors[3]
    own_dir, grad, grad_d = vectors[4], vectors[5], vectors[6]
    for i in range(position.shape[0]):
        for c in range(3):
            qi[c] = position[i, c] * scale
            q_goal[c] = goal[i, c] * scale
        r_i = radius[i] * scale
        goal_el, goal_az = goal_attitude[i, 0], goal_attitude[i, 1]
        unit_vector(goal_el, goal_az, goal_dir)  # J(n_i2d)
        cos_el = unit_vector(orientation[i, 1], orientation[i, 2], own_dir)  # J(n_i2)
        phi, contact, _, gamma, p, nbr_factor, nbr_dot_v = agent_potential(
            i, qi, r_i, q_goal, goal_dir, indptr, nbr_q, nbr_r, nbr_v, 0.0, fp, ip, tables,
            scratch, grad,
        )  # fmt: skip
        s = -1.0 if forward_only else sgn(p)  # sgn(p_i) of (4a), (4b); flyable: -1
        # --- (3a): u_i = -sgn(P_i) F_i - max(dPhi_i/dt, 0) / P_i, with the guard ---
        big_p = own_dir[0] * grad[0] + own_dir[1] * grad[1] + own_dir[2] * grad[2]
        grad_sq = grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2]
        f_mag = fp[F_K_U] * grad_sq + fp[F_K_Z] * gamma  # F_i
        dphi_dt = nbr_factor * nbr_dot_v  # sum_j grad_j Phi_i^T v_j
        sgn_p = sgn(big_p)
        p_safe = sgn_p * P_FLOOR if abs(big_p) < P_FLOOR else big_p
        u_raw = -sgn_p * f_mag - max(dphi_dt, 0.0) / p_safe
        guard = abs(u_raw) > u_bound
        u = min(max(u_raw, -u_bound), u_bound)
        if contact:
            u = 0.0
        # --- references (4a), (4b), smoothed by (5) ---
        ref_el, ref_az = reference_angles(grad[0], grad[1], grad[2], s, goal_el, goal_az, eps)
        lo_mps = lo[i] if math.isfinite(lo[i]) else 0.0
        hi_mps = hi[i] if math.isfinite(hi[i]) else math.inf
        u_flown = min(max(u, lo_mps / radius_m), hi_mps / radius_m) if has_bounds else u
        # --- d/dt phi^_nh: central difference along the flow, sgn(p_i) frozen [ext] ---
        v_sq = 0.0
        for c in range(3):
            v_sq += (u_flown * own_dir[c]) ** 2
        # the neighbours that can change Phi_i within the step move; the fastest sizes it
        nbr_sq = 0.0
        reach = fp[F_SENSING] + STEP_SPEED_MARGIN
        work = scratch[0]
        for ent in range(indptr[i], indptr[i + 1]):
            work[6, ent - indptr[i]] = 1.0
            if fp[F_SENSING] > 0.0:
                gap_sq = 0.0
                for c in range(3):
                    gap_sq += (qi[c] - nbr_q[ent, c] * scale) ** 2
                if gap_sq >= reach * reach:
                    work[6, ent - indptr[i]] = 0.0
                    continue
            w_sq = 0.0
            for c in range(3):
                w_sq += (nbr_v[ent, c] * scale) ** 2
            nbr_sq = max(nbr_sq, w_sq)
        speed = math.sqrt(max(v_sq, nbr_sq))
        rate_el = 0.0
        rate_az = 0.0
        if speed > 0.0:
            h = FD_DISPLACEMENT / speed
            el_ahead = az_ahead = el_behind = az_behind = 0.0
            flat = False
            for side in range(2):
                sign = 1.0 if side == 0 else -1.0
                for c in range(3):
                    dq = h * (u_flown * own_dir[c])
                    qd[c] = qi[c] + dq if side == 0 else qi[c] - dq
                _, touch, _, _, _, _, _ = agent_potential(
                    i, qd, r_i, q_goal, goal_dir, indptr, nbr_q, nbr_r, nbr_v, sign * h, fp,
                    ip, tables, scratch, grad_d,
                )  # fmt: skip
                flat = flat or touch
                el_d, az_d = reference_angles(
                    grad_d[0], grad_d[1], grad_d[2], s, goal_el, goal_az, eps
                )
                if side == 0:
                    el_ahead, az_ahead = el_d, az_d
                else:
                    el_behind, az_behind = el_d, az_d
            if not flat:
                rate_el = wrap(el_ahead - el_behind) / (2.0 * h)
                rate_az = wrap(az_ahead - az_behind) / (2.0 * h)
        # --- (3b), (3c) ---
        err_el = wrap(orientation[i, 1] - ref_el)
        err_az = wrap(orientation[i, 2] - ref_az)
        w2 = -k2 * err_el + rate_el
        w3 = -k3 * err_az + rate_az
        cos_w3 = cos_el * w3
        rho1 = math.sqrt(cos_w3 * cos_w3 + w2 * w2)
        phi_nh1 = math.atan2(s * cos_w3, s * w2)  # (4c)
        bank_ref = wrap(smoothstep_weight(rho1, eps) * wrap(phi_nh1))  # blended towards 0
        omega_out[i, 0] = -k1 * wrap(orientation[i, 0] - bank_ref)
        omega_out[i, 1] = w2
        omega_out[i, 2] = w3
        u_mps = u * radius_m
        u_out[i] = min(max(u_mps, lo_mps), hi_mps) if has_bounds else u_mps
        diag[D_U, i] = u
        diag[D_PHI, i] = phi
        diag[D_V, i] = phi + 0.5 * (err_el * err_el + err_az * err_az)  # V_i of (6)
        diag[D_P, i] = big_p
        diag[D_GUARD, i] = 1.0 if guard else 0.0
        diag[D_CONTACT, i] = 1.0 if contact else 0.0
        diag[D_RATE_EL, i] = rate_el
        diag[D_RATE_AZ, i] = rate_az
        diag[D_HAT_BANK, i] = bank_ref
        diag[D_HAT_EL, i] = ref_el
        diag[D_HAT_AZ, i] = ref_az
