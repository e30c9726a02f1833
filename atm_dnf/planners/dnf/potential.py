"""The Dipolar Navigation Function Phi_i of eq. (2) and its analytic gradients (numpy oracle).

The planner runs the compiled kernels of :mod:`atm_dnf.planners.dnf.kernels`;
this vectorised numpy implementation is kept as their test oracle, and its
gradients are checked against central differences (``tests/test_dnf_gradients.py``).

    Phi_i = N_i / (N_i^k + B_i)^(1/k),  N_i = gamma_i + f(G_i),  B_i = H_i G_i beta0_i
    gamma_i = |q_i - q_di|^2,  H_i = eps_nh + p_i^2,  p_i = J(n_i2d)^T (q_i - q_di)
    beta0_i = 1 - (|q_i| + r_i)^2          ("paper" workspace term)
            = (1 - r_i)^2 - |q_i|^2        ("smooth" workspace term, an extension)

All quantities are dimensionless: positions and radii are divided by the
workspace radius before they get here. The gradient is evaluated in scaled
form (everything divided by D = N^k + B, computed through logarithms), so it
is finite for any number of neighbours:

    grad Phi = D^(-1/k) [ (B/D) grad N - (N/k) (grad B)/D ]

Branches: on contact with a neighbour (G = 0) Phi = 1 and both gradients are
0. Where the agent's sphere crosses the workspace boundary (beta0 < 0, as
agent 2 of the paper's own Section V start) beta0 is clamped at 0: Phi = 1,
its boundary value, and the gradient is the one-sided gradient at the
boundary, pointing outwards, so the descent direction leads back inside.
(Keeping the raw formula there lets N^k + B turn negative: the relations form
then has no usable gradient at the paper's start.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from atm_dnf.planners.dnf.collision import (
    CollisionValue,
    product_form,
    relations_form,
    saturate,
)
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import BoolArray, FloatArray

_TINY = 1e-300


@dataclass(frozen=True)
class PotentialParams:
    """Dimensionless parameters of Phi_i (see ``docs/dnf-math.md``).

    No defaults here: the scenario's :class:`~atm_dnf.scenario.model.PlannerParams`
    declares them (build with :meth:`from_planner_params`).
    """

    k: float
    eps_nh: float
    X: float
    Y: float
    collision_form: str
    relation_lambda: float
    relation_h: float
    max_relation_neighbours: int
    sensing_radius: float | None  # normalised by the workspace radius
    f_form: str
    workspace_form: str

    @staticmethod
    def from_planner_params(params: PlannerParams, world_radius_m: float) -> PotentialParams:
        """The potential part of the scenario's ``[planner]`` table (sensing radius normalised)."""
        sensing = params.sensing_radius_m
        return PotentialParams(
            k=params.k,
            eps_nh=params.eps_nh,
            X=params.X,
            Y=params.Y,
            collision_form=params.collision_form,
            relation_lambda=params.relation_lambda,
            relation_h=params.relation_h,
            max_relation_neighbours=params.max_relation_neighbours,
            sensing_radius=None if sensing is None else sensing / world_radius_m,
            f_form=params.f_form,
            workspace_form=params.workspace_form,
        )


@dataclass(frozen=True)
class PotentialValue:
    """Phi_i of M agents and its gradients.

    Attributes
    ----------
    phi : ndarray, shape (M,)
    grad_own : ndarray, shape (M, 3)
        d Phi_i / d q_i.
    grad_nbr : ndarray, shape (M, K, 3)
        d Phi_i / d q_j for each neighbour slot (0 for invalid slots).
    contact : ndarray of bool, shape (M,)
        Touching a neighbour (G_i = 0).
    outside : ndarray of bool, shape (M,)
        The agent's sphere touches or crosses the workspace boundary
        (beta0_i <= 0; Phi_i held at 1).
    """

    phi: FloatArray
    grad_own: FloatArray
    grad_nbr: FloatArray
    contact: BoolArray
    outside: BoolArray


def f_term(g: FloatArray, X: float, Y: float, form: str) -> tuple[FloatArray, FloatArray]:
    """f(G) and f'(G): Y at G = 0, 0 for G >= X.

    ``cubic``: f = Y (1 - 3 s^2 + 2 s^3), C^1 at X; ``quintic``:
    f = Y (1 - 10 s^3 + 15 s^4 - 6 s^5), C^2 at X; s = G / X.

    Parameters
    ----------
    g : ndarray
        G_i >= 0.
    """
    s = np.minimum(np.maximum(g / X, 0.0), 1.0)
    if form == "cubic":
        f = Y * (1.0 - 3.0 * s**2 + 2.0 * s**3)
        df = Y * (-6.0 * s + 6.0 * s**2) / X
    elif form == "quintic":
        f = Y * (1.0 - 10.0 * s**3 + 15.0 * s**4 - 6.0 * s**5)
        df = Y * (-30.0 * s**2 + 60.0 * s**3 - 30.0 * s**4) / X
    else:
        raise ValueError(f"unknown f_form {form!r}")
    return f, df


def workspace_term(q: FloatArray, r: FloatArray, form: str) -> tuple[FloatArray, FloatArray]:
    """beta0_i and its gradient (shapes (...,), (..., 3)); > 0 inside the workspace.

    The paper's form ``1 - (|q| + r)^2`` is not differentiable at q = 0; its
    gradient there is taken as 0.

    Parameters
    ----------
    q : ndarray, shape (..., 3)
        Own normalised positions.
    r : ndarray, shape (...,) (broadcast against ``q[..., 0]``)
        Own normalised radii.
    """
    if form == "paper":
        norm = np.sqrt((q * q).sum(axis=-1))
        reach = norm + r
        nonzero = norm > 0.0
        if np.count_nonzero(nonzero) == nonzero.size:
            unit = q / norm[..., None]
        else:
            unit = np.where(nonzero[..., None], q / np.where(nonzero, norm, 1.0)[..., None], 0.0)
        return 1.0 - reach**2, -2.0 * reach[..., None] * unit
    if form == "smooth":
        return (1.0 - r) ** 2 - np.einsum("...c,...c->...", q, q), -2.0 * q
    raise ValueError(f"unknown workspace_form {form!r}")


def collision_value(
    b: FloatArray, valid: BoolArray, params: PotentialParams, n_valid: int | None = None
) -> CollisionValue:
    """G_i in the form selected by ``params.collision_form``.

    Parameters
    ----------
    b : ndarray, shape (..., K)
        Proximities after the sensing transform; any leading shape.
    valid : ndarray of bool, shape (..., K) (broadcast against ``b``)
    n_valid : int, optional
        ``count_nonzero(valid)`` if known (a shortcut of the product form).
    """
    if params.collision_form == "product":
        return product_form(b, valid, n_valid)
    if params.collision_form == "relations":
        # The relations form works on rows: flatten the leading axes.
        lead = b.shape[:-1]
        rows = (math.prod(lead), b.shape[-1])
        flat = relations_form(
            b.reshape(rows),
            np.broadcast_to(valid, b.shape).reshape(rows),
            lam=params.relation_lambda,
            h=params.relation_h,
            max_neighbours=params.max_relation_neighbours,
        )
        return CollisionValue(
            flat.log_g.reshape(lead),
            flat.dlog_g_dbeta.reshape(b.shape),
            flat.contact.reshape(lead),
        )
    raise ValueError(f"unknown collision_form {params.collision_form!r}")


class PotentialContext(NamedTuple):
    """What every evaluation of Phi_i within one planner tick shares.

    The agent's radius, goal and neighbour radii do not move when the
    positions are displaced (the d/dt phi_nh difference of
    :mod:`atm_dnf.planners.dnf.control`), so the terms built from them alone are
    computed once. Build with :func:`potential_context`.

    Attributes
    ----------
    r : ndarray, shape (M,)
        Own normalised radii.
    q_goal : ndarray, shape (M, 3)
        Normalised goal positions.
    goal_dir : ndarray, shape (M, 3)
        Unit vectors J(n_i2d) of the goal orientation.
    contact_radius_sq : ndarray, shape (M, K)
        ``(r_i + r_j)^2``.
    beta_s : ndarray, shape (M, K), or None
        ``d_s^2 - (r_i + r_j)^2`` with a sensing radius, else None.
    valid : ndarray of bool, shape (M, K)
        Which slots hold a usable neighbour.
    n_valid : int
        Number of valid slots (all rows).
    log_x : float
        log X.
    """

    r: FloatArray
    q_goal: FloatArray
    goal_dir: FloatArray
    contact_radius_sq: FloatArray
    beta_s: FloatArray | None
    valid: BoolArray
    n_valid: int
    log_x: float


def potential_context(
    r: FloatArray,
    q_goal: FloatArray,
    goal_dir: FloatArray,
    r_nbr: FloatArray,
    valid: BoolArray,
    params: PotentialParams,
) -> PotentialContext:
    """The position-independent part of Phi_i (shapes as in :func:`evaluate_potential`)."""
    contact_radius_sq = (r[:, None] + r_nbr) ** 2
    sensing = params.sensing_radius
    beta_s = None if sensing is None else sensing**2 - contact_radius_sq
    return PotentialContext(
        r,
        q_goal,
        goal_dir,
        contact_radius_sq,
        beta_s,
        valid,
        int(np.count_nonzero(valid)),
        float(np.log(params.X)),
    )


class PotentialTerms(NamedTuple):
    """Phi_i, its gradients and the terms the control law reuses.

    Leading shape ``(...)``: (M,) for one batch of agents, (2, M) for the
    displaced pair of the d/dt phi_nh difference.

    Attributes
    ----------
    phi : ndarray, shape (...,), or None
        Phi_i (None unless asked for).
    grad_own : ndarray, shape (..., 3)
        d Phi_i / d q_i.
    grad_nbr : ndarray, shape (..., K, 3), or None
        d Phi_i / d q_j (None unless asked for).
    contact, outside : ndarray of bool, shape (...,)
        As in :class:`PotentialValue`.
    error : ndarray, shape (..., 3)
        q_i - q_di.
    gamma : ndarray, shape (...,)
        |q_i - q_di|^2.
    p : ndarray, shape (...,)
        p_i = J(n_i2d)^T (q_i - q_di).
    """

    phi: FloatArray | None
    grad_own: FloatArray
    grad_nbr: FloatArray | None
    contact: BoolArray
    outside: BoolArray
    error: FloatArray
    gamma: FloatArray
    p: FloatArray


@np.errstate(under="ignore")  # underflow to 0 is harmless here; nothing else is ignored
def potential_terms(
    q: FloatArray,
    q_nbr: FloatArray,
    ctx: PotentialContext,
    params: PotentialParams,
    *,
    full: bool = True,
) -> PotentialTerms:
    """Phi_i and its gradients at positions ``q``, ``q_nbr`` (any leading shape).

    Parameters
    ----------
    q : ndarray, shape (..., 3)
        Own normalised positions; ``(...)`` is (M,) or (L, M).
    q_nbr : ndarray, shape (..., K, 3)
        Normalised neighbour positions.
    ctx : PotentialContext
        Radii, goals and validity of the M agents (broadcast over the leading
        axes).
    params : PotentialParams
    full : bool
        Also compute Phi_i and d Phi_i / d q_j. Without, only what the
        reference angles need (grad_own, contact).

    Returns
    -------
    PotentialTerms
    """
    k = params.k
    diff = q[..., None, :] - q_nbr  # q_i - q_j, (..., K, 3)
    beta = np.einsum("...c,...c->...", diff, diff) - ctx.contact_radius_sq
    if ctx.beta_s is None:
        coll = collision_value(beta, ctx.valid, params, ctx.n_valid)
        dlog_dbeta = coll.dlog_g_dbeta  # (..., K)
    else:
        b, db_dbeta = saturate(beta, ctx.beta_s)
        coll = collision_value(b, ctx.valid, params, ctx.n_valid)
        dlog_dbeta = coll.dlog_g_dbeta * db_dbeta
    contact = coll.contact
    any_contact = np.count_nonzero(contact) > 0
    # grad_{q_j} log G = -2 dlogG/dbeta_ij (q_i - q_j); grad_{q_i} log G is minus their sum
    grad_log_g_nbr = -2.0 * dlog_dbeta[..., None] * diff  # (..., K, 3)
    grad_log_g_own = -np.add.reduce(grad_log_g_nbr, axis=-2)  # (..., 3)

    log_g = np.where(contact, 0.0, coll.log_g) if any_contact else coll.log_g
    below_x = log_g < ctx.log_x
    near = np.count_nonzero(below_x) > 0  # else f = 0 and G f'(G) = 0 for every row
    if near:
        g_small = np.where(below_x, np.exp(np.minimum(log_g, 0.0)), params.X)
        f, df = f_term(g_small, params.X, params.Y, params.f_form)
        g_df = np.where(below_x, df * g_small, 0.0)  # G f'(G)

    e = q - ctx.q_goal
    gamma = np.einsum("...c,...c->...", e, e)
    p = np.einsum("...c,...c->...", ctx.goal_dir, e)
    h_nh = params.eps_nh + p**2
    grad_h = 2.0 * p[..., None] * ctx.goal_dir
    beta0, grad_beta0 = workspace_term(q, ctx.r, params.workspace_form)

    if near:
        n_val = gamma + f
        grad_n_own = 2.0 * e + g_df[..., None] * grad_log_g_own
    else:
        n_val = gamma
        grad_n_own = 2.0 * e
    log_n = np.log(np.maximum(n_val, _TINY))
    log_hg = np.log(h_nh) + log_g

    # Outside the workspace (beta0 < 0) the boundary value is held: beta0 is
    # clamped at 0, so Phi = 1 and the gradient is the one-sided boundary
    # gradient, which drives the agent back inside.
    outside = beta0 <= 0.0
    k_log_n = k * log_n
    if np.count_nonzero(outside):
        beta0 = np.maximum(beta0, 0.0)
        log_b = log_hg + np.log(np.where(outside, 1.0, beta0))
        log_d = np.where(outside, k_log_n, np.logaddexp(k_log_n, log_b))
    else:
        log_d = np.logaddexp(k_log_n, log_hg + np.log(beta0))

    log_d_k = log_d / k
    d_inv_k = np.exp(-log_d_k)  # D^(-1/k)
    w = np.exp(np.minimum(log_hg - log_d, 700.0))  # H G / D
    b_over_d = w * beta0
    grad_b_over_d = w[..., None] * (
        (beta0 / h_nh)[..., None] * grad_h + beta0[..., None] * grad_log_g_own + grad_beta0
    )
    n_k = n_val / k
    grad_own = d_inv_k[..., None] * (
        b_over_d[..., None] * grad_n_own - n_k[..., None] * grad_b_over_d
    )
    if any_contact:
        grad_own = np.where(contact[..., None], 0.0, grad_own)
    if not full:
        return PotentialTerms(None, grad_own, None, contact, outside, e, gamma, p)
    phi = np.where(n_val > 0.0, np.exp(log_n - log_d_k), 0.0)
    if near:
        nbr_factor = d_inv_k * (b_over_d * g_df - n_k * w * beta0)
    else:
        nbr_factor = d_inv_k * (-(n_k * w * beta0))  # b_over_d * 0 - x is exactly -x
    grad_nbr = nbr_factor[..., None, None] * grad_log_g_nbr
    if any_contact:
        phi = np.where(contact, 1.0, phi)
        grad_nbr = np.where(contact[..., None, None], 0.0, grad_nbr)
    return PotentialTerms(phi, grad_own, grad_nbr, contact, outside, e, gamma, p)


def evaluate_potential(
    q: FloatArray,
    r: FloatArray,
    q_goal: FloatArray,
    goal_dir: FloatArray,
    q_nbr: FloatArray,
    r_nbr: FloatArray,
    valid: BoolArray,
    params: PotentialParams,
) -> PotentialValue:
    """Phi_i and its gradients for a batch of M agents with K neighbour slots each.

    Parameters
    ----------
    q : ndarray, shape (M, 3)
        Own normalised positions.
    r : ndarray, shape (M,)
        Own normalised radii.
    q_goal : ndarray, shape (M, 3)
        Normalised goal positions.
    goal_dir : ndarray, shape (M, 3)
        Unit vectors J(n_i2d) of the goal orientation.
    q_nbr : ndarray, shape (M, K, 3)
        Normalised neighbour positions.
    r_nbr : ndarray, shape (M, K)
        Normalised neighbour radii.
    valid : ndarray of bool, shape (M, K)
        Which slots hold a usable neighbour.
    params : PotentialParams

    Returns
    -------
    PotentialValue
    """
    ctx = potential_context(r, q_goal, goal_dir, r_nbr, valid, params)
    t = potential_terms(q, q_nbr, ctx, params, full=True)
    assert t.phi is not None and t.grad_nbr is not None
    return PotentialValue(t.phi, t.grad_own, t.grad_nbr, t.contact, t.outside)
