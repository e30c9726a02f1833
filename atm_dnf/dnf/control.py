"""The control law (3)-(5) of the paper, vectorised over a batch of agents.

Given an agent's own state, its own goal and its neighbours' tracks (all
normalised by the workspace radius), :func:`dnf_commands` returns
(u, omega1, omega2, omega3):

    u_i      = -sgn(P_i) F_i - max(dPhi_i/dt, 0) / P_i                 (3a)
    omega_i1 = -k_phi1 (phi_i1 - phi^_nh1)                              (3b)
    omega_ik = -k_phik (phi_ik - phi^_nhk) + d/dt phi^_nhk,  k = 2, 3    (3c)

with F_i = k_u |grad Phi_i|^2 + k_z |q_i - q_di|^2, P_i = J_i^T grad Phi_i and
dPhi_i/dt = sum_j grad_j Phi_i^T v_j from the received neighbour velocities.
The references phi_nh (4a)-(4c) are smoothed near the goal by (5), blending on
the short arc.

d/dt phi^_nhk is computed without memory (the planner stays a pure function of
the observation): the smoothed reference angle is evaluated at the positions
one small time step h ahead of and behind the present along the current flow
(own velocity u_i J_i, neighbour velocities from their tracks), with sgn(p_i)
frozen, and differenced centrally: error O(h^2) with h chosen so that the
largest displacement is 1e-6 workspace radii.

Guard for P_i -> 0 (the paper's Remark): |u_i| is bounded by ``u_bound``
workspace radii per second; each activation is reported in ``guard_active``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.dnf.potential import PotentialParams, evaluate_potential
from atm_dnf.state import BoolArray, FloatArray, forward_unit_vector, wrap_angle

_FD_DISPLACEMENT = 1e-6  # [workspace radii] displacement of the d/dt phi_nh difference
_P_FLOOR = 1e-12  # |P_i| below this is treated as this, sign kept


@dataclass(frozen=True)
class ControlGains:
    """Gains of (3); ``k_phi`` is (bank, elevation, azimuth)."""

    k_u: float = 1.0
    k_z: float = 1.0
    k_phi: tuple[float, float, float] = (2.0, 2.0, 2.0)
    eps: float = 0.05
    u_bound: float = 5.0  # [workspace radii / s]


@dataclass(frozen=True)
class NormalisedInputs:
    """A batch of M observations in workspace-radius units.

    Attributes
    ----------
    q : (M, 3) own positions; r : (M,) own radii; angles : (M, 3) own
    (bank, elevation, azimuth) [rad]; q_goal : (M, 3); goal_angles : (M, 2)
    goal (elevation, azimuth) [rad]; q_nbr : (M, K, 3); r_nbr : (M, K);
    v_nbr : (M, K, 3) neighbour velocities [radii/s]; valid : (M, K).
    """

    q: FloatArray
    r: FloatArray
    angles: FloatArray
    q_goal: FloatArray
    goal_angles: FloatArray
    q_nbr: FloatArray
    r_nbr: FloatArray
    v_nbr: FloatArray
    valid: BoolArray


@dataclass(frozen=True)
class ControlOutput:
    """Commands (normalised speed) and diagnostics of M agents.

    Attributes
    ----------
    u : (M,) [workspace radii / s]; omega : (M, 3) [rad/s];
    phi : (M,); phi_hat : (M, 3) smoothed references [rad];
    lyapunov_terms : (M,) V_i of eq. (6); guard_active : (M,) bool;
    p_along_gradient : (M,) P_i; contact : (M,) bool.
    """

    u: FloatArray
    omega: FloatArray
    phi: FloatArray
    phi_hat: FloatArray
    lyapunov_terms: FloatArray
    guard_active: BoolArray
    p_along_gradient: FloatArray
    contact: BoolArray


def sgn(x: FloatArray) -> FloatArray:
    """The paper's sign: 1 for x >= 0, -1 otherwise."""
    return np.where(x >= 0.0, 1.0, -1.0)


def smoothstep_weight(rho: FloatArray, eps: float) -> FloatArray:
    """Weight of phi_nh in (5): (3 rho^2 eps - 2 rho^3) / eps^3 for rho <= eps, else 1."""
    t = np.clip(rho / eps, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def blend_angle(phi_nh: FloatArray, phi_d: FloatArray, rho: FloatArray, eps: float) -> FloatArray:
    """Smoothed reference of (5), blended on the short arc between phi_d and phi_nh."""
    return wrap_angle(phi_d + smoothstep_weight(rho, eps) * wrap_angle(phi_nh - phi_d))


def reference_angles(
    grad: FloatArray, s: FloatArray, goal_angles: FloatArray, eps: float
) -> FloatArray:
    """Smoothed elevation and azimuth references (4a), (4b), (5).

    Parameters
    ----------
    grad : ndarray, shape (M, 3)
        grad_i Phi_i.
    s : ndarray, shape (M,)
        sgn(p_i) (or -1 for forward-only flight).
    goal_angles : ndarray, shape (M, 2)
        Goal (elevation, azimuth) [rad].

    Returns
    -------
    ndarray, shape (M, 2)
        (phi^_nh2, phi^_nh3) [rad].
    """
    gx, gy, gz = grad[:, 0], grad[:, 1], grad[:, 2]
    rho3 = np.hypot(gx, gy)
    rho2 = np.sqrt(rho3**2 + gz**2)
    phi_nh3 = np.arctan2(s * gy, s * gx)
    phi_nh2 = np.arctan2(-s * gz, rho3)
    el = blend_angle(phi_nh2, goal_angles[:, 0], rho2, eps)
    az = blend_angle(phi_nh3, goal_angles[:, 1], rho3, eps)
    return np.stack([el, az], axis=1)


def dnf_commands(
    x: NormalisedInputs,
    potential: PotentialParams,
    gains: ControlGains,
    *,
    forward_only: bool = False,
    speed_bounds: tuple[FloatArray, FloatArray] | None = None,
) -> ControlOutput:
    """The control law (3)-(5) for a batch of agents.

    Parameters
    ----------
    x : NormalisedInputs
        M observations in workspace-radius units.
    potential : PotentialParams
    gains : ControlGains
    forward_only : bool
        ``flyable`` policy: sgn(p_i) is fixed to -1 (follow the descent
        direction of Phi) and the caller clamps u to the speed envelope.
    speed_bounds : (lo, hi) arrays of shape (M,), optional
        With ``forward_only``: the speed envelope in workspace radii per second.
        The reference rate d/dt phi_nh is then evaluated along the speed the
        aircraft will fly (u clamped to it), not along the unclamped law (3a),
        which can exceed it by orders of magnitude and turns the feed-forward
        into a high-gain loop that a lagging 6-DOF aircraft cannot follow.
    """
    goal_dir = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    own_dir = forward_unit_vector(x.angles[:, 1], x.angles[:, 2])
    pot = evaluate_potential(x.q, x.r, x.q_goal, goal_dir, x.q_nbr, x.r_nbr, x.valid, potential)
    grad = pot.grad_own
    e = x.q - x.q_goal
    p = np.einsum("mc,mc->m", goal_dir, e)
    s = -np.ones_like(p) if forward_only else sgn(p)

    big_p = np.einsum("mc,mc->m", own_dir, grad)
    f_mag = gains.k_u * np.einsum("mc,mc->m", grad, grad) + gains.k_z * np.einsum("mc,mc->m", e, e)
    v_nbr = np.where(x.valid[:, :, None], x.v_nbr, 0.0)
    dphi_dt = np.einsum("mkc,mkc->m", pot.grad_nbr, v_nbr)
    p_safe = np.where(np.abs(big_p) < _P_FLOOR, sgn(big_p) * _P_FLOOR, big_p)
    u_raw = -sgn(big_p) * f_mag - np.maximum(dphi_dt, 0.0) / p_safe
    guard = np.abs(u_raw) > gains.u_bound
    u = np.clip(u_raw, -gains.u_bound, gains.u_bound)
    u = np.where(pot.contact, 0.0, u)

    ref = reference_angles(grad, s, x.goal_angles, gains.eps)
    u_flown = u if speed_bounds is None else np.clip(u, speed_bounds[0], speed_bounds[1])
    ref_rate = _reference_rate(x, potential, gains.eps, s, goal_dir, u_flown, own_dir, v_nbr)

    k1, k2, k3 = gains.k_phi
    err_el = wrap_angle(x.angles[:, 1] - ref[:, 0])
    err_az = wrap_angle(x.angles[:, 2] - ref[:, 1])
    w2 = -k2 * err_el + ref_rate[:, 0]
    w3 = -k3 * err_az + ref_rate[:, 1]
    cos_el = np.cos(x.angles[:, 1])
    rho1 = np.sqrt((cos_el * w3) ** 2 + w2**2)
    phi_nh1 = np.arctan2(s * cos_el * w3, s * w2)
    bank_ref = blend_angle(phi_nh1, np.zeros_like(phi_nh1), rho1, gains.eps)
    w1 = -k1 * wrap_angle(x.angles[:, 0] - bank_ref)
    omega = np.stack([w1, w2, w3], axis=1)
    phi_hat = np.stack([bank_ref, ref[:, 0], ref[:, 1]], axis=1)
    v_terms = pot.phi + 0.5 * (err_el**2 + err_az**2)
    return ControlOutput(u, omega, pot.phi, phi_hat, v_terms, guard, big_p, pot.contact)


def _reference_rate(
    x: NormalisedInputs,
    potential: PotentialParams,
    eps: float,
    s: FloatArray,
    goal_dir: FloatArray,
    u: FloatArray,
    own_dir: FloatArray,
    v_nbr: FloatArray,
) -> FloatArray:
    """d/dt of the smoothed (elevation, azimuth) references along the flow, shape (M, 2)."""
    v_own = u[:, None] * own_dir
    speed = np.maximum(
        np.linalg.norm(v_own, axis=1), np.max(np.linalg.norm(v_nbr, axis=2), axis=1, initial=0.0)
    )
    moving = speed > 0.0
    h = np.where(moving, _FD_DISPLACEMENT / np.where(moving, speed, 1.0), 0.0)

    # One batched evaluation of 2M rows: [ahead; behind].
    dq = h[:, None] * v_own
    dqn = h[:, None, None] * v_nbr
    pv = evaluate_potential(
        np.concatenate([x.q + dq, x.q - dq]),
        np.concatenate([x.r, x.r]),
        np.concatenate([x.q_goal, x.q_goal]),
        np.concatenate([goal_dir, goal_dir]),
        np.concatenate([x.q_nbr + dqn, x.q_nbr - dqn]),
        np.concatenate([x.r_nbr, x.r_nbr]),
        np.concatenate([x.valid, x.valid]),
        potential,
    )
    refs = reference_angles(
        pv.grad_own, np.concatenate([s, s]), np.concatenate([x.goal_angles, x.goal_angles]), eps
    )
    m = x.q.shape[0]
    ahead, behind = refs[:m], refs[m:]
    rate = wrap_angle(ahead - behind) / np.where(moving, 2.0 * h, 1.0)[:, None]
    flat = pv.contact[:m] | pv.contact[m:] | ~moving
    return np.where(flat[:, None], 0.0, rate)
