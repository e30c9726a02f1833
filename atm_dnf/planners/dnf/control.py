"""The control law (3)-(5) of the paper, vectorised over a batch of agents (numpy oracle).

The planner runs the compiled kernels of :mod:`atm_dnf.planners.dnf.kernels`;
this implementation is kept as their test oracle (``tests/test_dnf_kernels.py``).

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
largest displacement is 1e-6 workspace radii. With a sensing radius d_s only
the neighbours closer than d_s + 5e-5 move along their velocities (the others
cannot change Phi_i within the step: beyond d_s, b_ij = 1 with every derivative
0), so that tracks farther away leave the command unchanged to the bit.

Guard for P_i -> 0 (the paper's Remark): |u_i| is bounded by ``u_bound``
workspace radii per second; each activation is reported in ``guard_active``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.planners.dnf.potential import (
    PotentialContext,
    PotentialParams,
    potential_context,
    potential_terms,
)
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import BoolArray, FloatArray

_FD_DISPLACEMENT = 1e-6  # [workspace radii] displacement of the d/dt phi_nh difference
STEP_SPEED_MARGIN = 5e-5  # [workspace radii] beyond d_s: neighbours sizing the difference step
_P_FLOOR = 1e-12  # |P_i| below this is treated as this, sign kept
_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ControlGains:
    """Gains of (3); ``k_phi`` is (bank, elevation, azimuth).

    No defaults here: the scenario's :class:`~atm_dnf.scenario.model.PlannerParams`
    declares them (build with :meth:`from_planner_params`).
    """

    k_u: float
    k_z: float
    k_phi: tuple[float, float, float]
    eps: float
    u_bound: float  # [workspace radii / s]

    @staticmethod
    def from_planner_params(params: PlannerParams) -> ControlGains:
        """The gains of the scenario's ``[planner]`` table."""
        k1, k2, k3 = params.k_phi
        return ControlGains(
            k_u=params.k_u,
            k_z=params.k_z,
            k_phi=(float(k1), float(k2), float(k3)),
            eps=params.eps,
            u_bound=params.u_bound,
        )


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
    p_along_gradient : (M,) P_i; contact : (M,) bool;
    reference_rate : (M, 2) d/dt of the (elevation, azimuth) references [rad/s].
    """

    u: FloatArray
    omega: FloatArray
    phi: FloatArray
    phi_hat: FloatArray
    lyapunov_terms: FloatArray
    guard_active: BoolArray
    p_along_gradient: FloatArray
    contact: BoolArray
    reference_rate: FloatArray


def sgn(x: FloatArray) -> FloatArray:
    """The paper's sign: 1 for x >= 0, -1 otherwise."""
    return np.where(x >= 0.0, 1.0, -1.0)


def wrap(angle_rad: FloatArray) -> FloatArray:
    """:func:`atm_dnf.state.wrap_angle` for float arrays, without the conversion."""
    return np.pi - np.mod(np.pi - angle_rad, _TWO_PI)


def smoothstep_weight(rho: FloatArray, eps: float) -> FloatArray:
    """Weight of phi_nh in (5): (3 rho^2 eps - 2 rho^3) / eps^3 for rho <= eps, else 1.

    ``rho`` >= 0 (a norm).
    """
    t = np.minimum(rho / eps, 1.0)
    return t * t * (3.0 - 2.0 * t)


def blend_angle(phi_nh: FloatArray, phi_d: FloatArray, rho: FloatArray, eps: float) -> FloatArray:
    """Smoothed reference of (5), blended on the short arc between phi_d and phi_nh."""
    return wrap(phi_d + smoothstep_weight(rho, eps) * wrap(phi_nh - phi_d))


def reference_angles(
    grad: FloatArray, s: FloatArray, goal_angles: FloatArray, eps: float
) -> FloatArray:
    """Smoothed elevation and azimuth references (4a), (4b), (5).

    Parameters
    ----------
    grad : ndarray, shape (..., M, 3)
        grad_i Phi_i (any leading axes before M).
    s : ndarray, shape (M,)
        sgn(p_i) (or -1 for forward-only flight).
    goal_angles : ndarray, shape (M, 2)
        Goal (elevation, azimuth) [rad].
    eps : float
        Smoothing radius of (5).

    Returns
    -------
    ndarray, shape (..., M, 2)
        (phi^_nh2, phi^_nh3) [rad].
    """
    gx, gy, gz = grad[..., 0], grad[..., 1], grad[..., 2]
    shape = (*grad.shape[:-1], 2)
    rho = np.empty(shape)  # (rho_2, rho_3) = (|grad|, |(grad_x, grad_y)|)
    phi_nh = np.empty(shape)
    rho3 = np.hypot(gx, gy, out=rho[..., 1])
    np.sqrt(rho3**2 + gz**2, out=rho[..., 0])
    np.arctan2(-s * gz, rho3, out=phi_nh[..., 0])
    np.arctan2(s * gy, s * gx, out=phi_nh[..., 1])
    return blend_angle(phi_nh, goal_angles, rho, eps)


def unit_vectors(elevation: FloatArray, azimuth: FloatArray) -> tuple[FloatArray, FloatArray]:
    """J(n_2) of :func:`atm_dnf.state.forward_unit_vector` (same values) and cos(elevation).

    Returns
    -------
    ndarray, shape (..., 3), and ndarray, shape (...)
    """
    cos_el = np.cos(elevation)
    out = np.empty((*elevation.shape, 3))
    np.multiply(np.cos(azimuth), cos_el, out=out[..., 0])
    np.multiply(np.sin(azimuth), cos_el, out=out[..., 1])
    np.negative(np.sin(elevation), out=out[..., 2])
    return out, cos_el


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
    angles = x.angles
    goal_dir, _ = unit_vectors(x.goal_angles[:, 0], x.goal_angles[:, 1])
    own_dir, cos_el = unit_vectors(angles[:, 1], angles[:, 2])
    ctx = potential_context(x.r, x.q_goal, goal_dir, x.r_nbr, x.valid, potential)
    pot = potential_terms(x.q, x.q_nbr, ctx, potential, full=True)
    assert pot.phi is not None and pot.grad_nbr is not None
    grad, contact = pot.grad_own, pot.contact
    s = np.full(grad.shape[0], -1.0) if forward_only else sgn(pot.p)

    big_p = np.einsum("mc,mc->m", own_dir, grad)
    f_mag = gains.k_u * np.einsum("mc,mc->m", grad, grad) + gains.k_z * pot.gamma
    if ctx.n_valid == x.valid.size and x.v_nbr.flags.c_contiguous:
        v_nbr = x.v_nbr  # what np.where would give (same layout: einsum below depends on it)
    else:
        v_nbr = np.where(x.valid[:, :, None], x.v_nbr, 0.0)
    dphi_dt = np.einsum("mkc,mkc->m", pot.grad_nbr, v_nbr)
    sgn_p = sgn(big_p)
    tiny = np.abs(big_p) < _P_FLOOR
    p_safe = np.where(tiny, sgn_p * _P_FLOOR, big_p) if np.count_nonzero(tiny) else big_p
    u_raw = -sgn_p * f_mag - np.maximum(dphi_dt, 0.0) / p_safe
    guard = np.abs(u_raw) > gains.u_bound
    u = np.minimum(np.maximum(u_raw, -gains.u_bound), gains.u_bound)
    if np.count_nonzero(contact):
        u = np.where(contact, 0.0, u)

    ref = reference_angles(grad, s, x.goal_angles, gains.eps)  # (M, 2)
    u_flown = u if speed_bounds is None else np.clip(u, speed_bounds[0], speed_bounds[1])
    ref_rate = _reference_rate(x, ctx, potential, gains.eps, s, u_flown, own_dir, v_nbr)

    k1, k2, k3 = gains.k_phi
    err = wrap(angles[:, 1:] - ref)  # (elevation, azimuth) errors
    w23 = np.array([-k2, -k3]) * err + ref_rate
    w2, w3 = w23[:, 0], w23[:, 1]
    cos_w3 = cos_el * w3
    rho1 = np.sqrt(cos_w3**2 + w2**2)
    phi_nh1 = np.arctan2(s * cos_w3, s * w2)
    bank_ref = wrap(smoothstep_weight(rho1, gains.eps) * wrap(phi_nh1))  # blend towards 0
    omega = np.empty((grad.shape[0], 3))
    np.multiply(-k1, wrap(angles[:, 0] - bank_ref), out=omega[:, 0])
    omega[:, 1:] = w23
    phi_hat = np.empty_like(omega)
    phi_hat[:, 0] = bank_ref
    phi_hat[:, 1:] = ref
    err_sq = err * err
    v_terms = pot.phi + 0.5 * (err_sq[:, 0] + err_sq[:, 1])
    return ControlOutput(u, omega, pot.phi, phi_hat, v_terms, guard, big_p, contact, ref_rate)


def _reference_rate(
    x: NormalisedInputs,
    ctx: PotentialContext,
    potential: PotentialParams,
    eps: float,
    s: FloatArray,
    u: FloatArray,
    own_dir: FloatArray,
    v_nbr: FloatArray,
) -> FloatArray:
    """d/dt of the smoothed (elevation, azimuth) references along the flow, shape (M, 2).

    Parameters
    ----------
    x : NormalisedInputs
    ctx : PotentialContext
        The position-independent terms of the current evaluation.
    potential : PotentialParams
    eps : float
        Smoothing radius of (5).
    s : ndarray, shape (M,)
        sgn(p_i) at the present, held fixed over the difference.
    u : ndarray, shape (M,)
        Own speed along the flow [radii/s].
    own_dir : ndarray, shape (M, 3)
        J(n_i2).
    v_nbr : ndarray, shape (M, K, 3)
        Neighbour velocities (0 in invalid slots) [radii/s].
    """
    v_own = u[:, None] * own_dir
    # With a sensing radius, neighbours farther than d_s + STEP_SPEED_MARGIN cannot change
    # Phi_i within the step (b_ij = 1 and every derivative 0): they are held still, so that
    # tracks beyond it change nothing at all.
    if potential.sensing_radius is not None:
        gap = x.q[:, None, :] - x.q_nbr
        reach = potential.sensing_radius + STEP_SPEED_MARGIN
        near = np.add.reduce(gap * gap, axis=2) < reach * reach
        v_nbr = np.where(near[:, :, None], v_nbr, 0.0)
    # max(|v_own|, max_j |v_j|); sqrt is monotone, so one sqrt of the largest square
    nbr_sq = np.maximum.reduce(np.add.reduce(v_nbr * v_nbr, axis=2), axis=1, initial=0.0)
    speed = np.sqrt(np.maximum(np.add.reduce(v_own * v_own, axis=1), nbr_sq))
    moving = speed > 0.0
    all_moving = np.count_nonzero(moving) == moving.size
    if all_moving:
        h = _FD_DISPLACEMENT / speed
    else:
        h = np.where(moving, _FD_DISPLACEMENT / np.where(moving, speed, 1.0), 0.0)

    # One batched evaluation of the (2, M) displaced states: [ahead, behind].
    dq = h[:, None] * v_own
    dqn = h[:, None, None] * v_nbr
    q = np.empty((2, *dq.shape))
    np.add(x.q, dq, out=q[0])
    np.subtract(x.q, dq, out=q[1])
    q_nbr = np.empty((2, *dqn.shape))
    np.add(x.q_nbr, dqn, out=q_nbr[0])
    np.subtract(x.q_nbr, dqn, out=q_nbr[1])
    pv = potential_terms(q, q_nbr, ctx, potential, full=False)
    refs = reference_angles(pv.grad_own, s, x.goal_angles, eps)  # (2, M, 2)
    if all_moving:
        rate = wrap(refs[0] - refs[1]) / (2.0 * h)[:, None]
    else:
        rate = wrap(refs[0] - refs[1]) / np.where(moving, 2.0 * h, 1.0)[:, None]
    flat = pv.contact[0] | pv.contact[1] | ~moving
    return np.where(flat[:, None], 0.0, rate) if np.count_nonzero(flat) else rate
