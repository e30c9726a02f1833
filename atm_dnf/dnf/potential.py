"""The Dipolar Navigation Function Phi_i of eq. (2) and its analytic gradients.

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

from dataclasses import dataclass

import numpy as np

from atm_dnf.dnf.collision import (
    CollisionValue,
    product_form,
    proximity,
    relations_form,
    sensing_transform,
)
from atm_dnf.state import BoolArray, FloatArray

_TINY = 1e-300


@dataclass(frozen=True)
class PotentialParams:
    """Dimensionless parameters of Phi_i (see ``docs/dnf-math.md``)."""

    k: float = 2.0
    eps_nh: float = 0.05
    X: float = 0.05
    Y: float = 0.05
    collision_form: str = "product"
    relation_lambda: float = 1.0
    relation_h: float = 1.0
    max_relation_neighbours: int = 6
    sensing_radius: float | None = None  # normalised by the workspace radius
    f_form: str = "cubic"
    workspace_form: str = "paper"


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
    s = np.clip(g / X, 0.0, 1.0)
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
    """beta0_i and its gradient (shape (M,), (M, 3)); > 0 inside the workspace.

    The paper's form ``1 - (|q| + r)^2`` is not differentiable at q = 0; its
    gradient there is taken as 0.
    """
    if form == "paper":
        norm = np.linalg.norm(q, axis=1)
        beta0 = 1.0 - (norm + r) ** 2
        unit = np.where(norm[:, None] > 0.0, q / np.where(norm > 0.0, norm, 1.0)[:, None], 0.0)
        grad = -2.0 * (norm + r)[:, None] * unit
        return beta0, grad
    if form == "smooth":
        return (1.0 - r) ** 2 - np.einsum("mc,mc->m", q, q), -2.0 * q
    raise ValueError(f"unknown workspace_form {form!r}")


def collision_value(b: FloatArray, valid: BoolArray, params: PotentialParams) -> CollisionValue:
    """G_i in the form selected by ``params.collision_form``."""
    if params.collision_form == "product":
        return product_form(b, valid)
    if params.collision_form == "relations":
        return relations_form(
            b,
            valid,
            lam=params.relation_lambda,
            h=params.relation_h,
            max_neighbours=params.max_relation_neighbours,
        )
    raise ValueError(f"unknown collision_form {params.collision_form!r}")


@np.errstate(under="ignore")  # underflow to 0 is harmless here; nothing else is ignored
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
    k = params.k
    beta, diff = proximity(q, r, q_nbr, r_nbr)
    b, db_dbeta = sensing_transform(beta, r, r_nbr, params.sensing_radius)
    coll = collision_value(b, valid, params)
    dlog_dbeta = coll.dlog_g_dbeta * db_dbeta  # (M, K)
    # grad_{q_i} log G and grad_{q_j} log G
    grad_log_g_nbr = -2.0 * dlog_dbeta[:, :, None] * diff  # (M, K, 3)
    grad_log_g_own = -np.sum(grad_log_g_nbr, axis=1)  # (M, 3)

    log_g = np.where(coll.contact, 0.0, coll.log_g)
    below_x = log_g < np.log(params.X)
    g_small = np.where(below_x, np.exp(np.minimum(log_g, 0.0)), params.X)
    f, df = f_term(g_small, params.X, params.Y, params.f_form)
    g_df = np.where(below_x, df * g_small, 0.0)  # G f'(G)

    e = q - q_goal
    gamma = np.einsum("mc,mc->m", e, e)
    p = np.einsum("mc,mc->m", goal_dir, e)
    h_nh = params.eps_nh + p**2
    grad_h = 2.0 * p[:, None] * goal_dir
    beta0, grad_beta0 = workspace_term(q, r, params.workspace_form)

    n_val = gamma + f
    grad_n_own = 2.0 * e + g_df[:, None] * grad_log_g_own
    log_n = np.log(np.maximum(n_val, _TINY))
    log_h = np.log(h_nh)

    # Outside the workspace (beta0 < 0) the boundary value is held: beta0 is
    # clamped at 0, so Phi = 1 and the gradient is the one-sided boundary
    # gradient, which drives the agent back inside.
    outside = beta0 <= 0.0
    beta0 = np.maximum(beta0, 0.0)
    log_b = log_h + log_g + np.log(np.where(outside, 1.0, beta0))
    log_d = np.where(outside, k * log_n, np.logaddexp(k * log_n, log_b))

    d_inv_k = np.exp(-log_d / k)
    phi = np.where(n_val > 0.0, np.exp(log_n - log_d / k), 0.0)
    w = np.exp(np.minimum(log_h + log_g - log_d, 700.0))  # H G / D
    b_over_d = w * beta0
    grad_b_over_d = w[:, None] * (
        (beta0 / h_nh)[:, None] * grad_h + beta0[:, None] * grad_log_g_own + grad_beta0
    )
    grad_own = d_inv_k[:, None] * (
        b_over_d[:, None] * grad_n_own - (n_val / k)[:, None] * grad_b_over_d
    )
    nbr_factor = d_inv_k * (b_over_d * g_df - (n_val / k) * w * beta0)  # (M,)
    grad_nbr = nbr_factor[:, None, None] * grad_log_g_nbr

    blocked = coll.contact
    phi = np.where(blocked, 1.0, phi)
    grad_own = np.where(blocked[:, None], 0.0, grad_own)
    grad_nbr = np.where(blocked[:, None, None], 0.0, grad_nbr)
    return PotentialValue(phi, grad_own, grad_nbr, coll.contact, outside)
