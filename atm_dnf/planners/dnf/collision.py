"""The collision function G_i of the DNF and its sensitivity to each neighbour (numpy oracle of
:mod:`atm_dnf.planners.dnf.kernels`).

Everything here is dimensionless (positions divided by the workspace radius).
G_i is returned through its logarithm, so that a product over hundreds of
neighbours neither overflows nor underflows, together with
``dlogG/dbeta_ij`` for every neighbour slot: the gradient with respect to the
own position and to each neighbour's position then follows by the chain rule
``grad beta_ij = +-2 (q_i - q_j)``.

Two forms (``docs/dnf-math.md``):

* product form: ``G_i = prod_j b_ij``;
* relations form: ``G_i = prod_R g_R`` over every non-empty subset R of
  agent i's (at most ``max_neighbours`` nearest) neighbours, with
  ``b_R = sum_{j in R} b_ij``, ``B_Rc`` the product of the other relations of
  the same level, and ``g_R = b_R + lambda b_R / (b_R + B_Rc^(1/h))``.

``b_ij`` is ``beta_ij = |q_i - q_j|^2 - (r_i + r_j)^2`` or, with a sensing
radius ``d_s``, the C^2 saturation ``1 - (1 - beta_ij/beta_s)^3`` (1 beyond
the sensing edge). Invalid (missing, stale) neighbours contribute nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

from atm_dnf.state import BoolArray, FloatArray


@dataclass(frozen=True)
class CollisionValue:
    """G_i of M agents and its sensitivities.

    Attributes
    ----------
    log_g : ndarray, shape (M,)
        log G_i (meaningless where ``contact``).
    dlog_g_dbeta : ndarray, shape (M, K)
        d log G_i / d beta_ij for every neighbour slot (0 for invalid slots).
    contact : ndarray of bool, shape (M,)
        Some valid neighbour touches or overlaps agent i (beta_ij <= 0): G_i = 0.
    """

    log_g: FloatArray
    dlog_g_dbeta: FloatArray
    contact: BoolArray


def proximity(
    q: FloatArray, r: FloatArray, q_nbr: FloatArray, r_nbr: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """beta_ij and the separation vector q_i - q_j.

    Parameters
    ----------
    q : ndarray, shape (M, 3)
        Own normalised positions.
    r : ndarray, shape (M,)
        Own normalised radii.
    q_nbr : ndarray, shape (M, K, 3)
        Neighbour normalised positions.
    r_nbr : ndarray, shape (M, K)
        Neighbour normalised radii.

    Returns
    -------
    beta : ndarray, shape (M, K)
    diff : ndarray, shape (M, K, 3)
        ``q_i - q_j``.
    """
    diff = q[:, None, :] - q_nbr
    beta = np.einsum("mkc,mkc->mk", diff, diff) - (r[:, None] + r_nbr) ** 2
    return beta, diff


def sensing_transform(
    beta: FloatArray, r: FloatArray, r_nbr: FloatArray, sensing_radius: float | None
) -> tuple[FloatArray, FloatArray]:
    """The proximity actually used, b(beta), and db/dbeta.

    Without a sensing radius b = beta. With one, x = beta / beta_s where
    ``beta_s = d_s^2 - (r_i + r_j)^2``, ``b = 1 - (1 - x)^3`` for x < 1 and
    ``b = 1`` beyond: C^2 at the sensing edge, equal to the unsaturated
    function's first-order behaviour near contact (b ~ 3x).

    Parameters
    ----------
    beta : ndarray, shape (M, K)
    r, r_nbr : ndarray, shapes (M,), (M, K)
    sensing_radius : float or None
        Normalised sensing radius d_s (> r_i + r_j).
    """
    if sensing_radius is None:
        return beta, np.ones_like(beta)
    return saturate(beta, sensing_radius**2 - (r[:, None] + r_nbr) ** 2)


def saturate(beta: FloatArray, beta_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """b = 1 - (1 - beta/beta_s)^3 below the sensing edge, 1 beyond, and db/dbeta.

    Parameters
    ----------
    beta : ndarray, shape (..., K)
        Proximities beta_ij.
    beta_s : ndarray, shape (..., K) (broadcast against ``beta``)
        ``d_s^2 - (r_i + r_j)^2`` > 0.
    """
    one_minus = np.maximum(1.0 - beta / beta_s, 0.0)  # 0 at and beyond the edge
    return 1.0 - one_minus**3, 3.0 * one_minus**2 / beta_s


def product_form(b: FloatArray, valid: BoolArray, n_valid: int | None = None) -> CollisionValue:
    """Product form G_i = prod_j b_ij over valid neighbours.

    Parameters
    ----------
    b : ndarray, shape (..., K)
        Proximities (after the sensing transform); any leading shape.
    valid : ndarray of bool, shape (..., K) (broadcast against ``b``)
    n_valid : int, optional
        ``count_nonzero(valid)`` if known. When every valid slot is clear
        (b > 0), there is then no contact without a second pass.
    """
    usable = valid & (b > 0.0)
    n_usable = np.count_nonzero(usable)
    if n_valid is not None and n_usable * valid.size == n_valid * usable.size:
        contact = np.zeros(b.shape[:-1], dtype=bool)
    else:
        contact = np.any(valid & (b <= 0.0), axis=-1)
    if n_usable == usable.size:  # every slot valid and clear: safe = b
        return CollisionValue(np.add.reduce(np.log(b), axis=-1), 1.0 / b, contact)
    safe = np.where(usable, b, 1.0)
    return CollisionValue(np.add.reduce(np.log(safe), axis=-1), usable / safe, contact)


@dataclass(frozen=True)
class _RelationTables:
    """Index tables of all relations over m neighbour slots."""

    membership: FloatArray  # (nR, m) 1.0 where slot j is in relation R
    same_level_other: FloatArray  # (nR, nR) 1.0 where R' != R has the level of R


@lru_cache(maxsize=16)
def _relation_tables(m: int) -> _RelationTables:
    subsets = [c for level in range(1, m + 1) for c in combinations(range(m), level)]
    membership = np.zeros((len(subsets), m))
    for row, subset in enumerate(subsets):
        membership[row, list(subset)] = 1.0
    level = membership.sum(axis=1)
    same = (level[:, None] == level[None, :]) & ~np.eye(len(subsets), dtype=bool)
    membership.setflags(write=False)
    same_f = same.astype(float)
    same_f.setflags(write=False)
    return _RelationTables(membership, same_f)


def relations_form(
    b: FloatArray,
    valid: BoolArray,
    *,
    lam: float,
    h: float,
    max_neighbours: int,
) -> CollisionValue:
    """Relations form of Dimarogonas et al. (2006) over the nearest neighbours.

    Only the ``max_neighbours`` valid neighbours with the smallest b take part
    (2^m - 1 relations for m of them): farther ones are ignored, which keeps
    the cost bounded and float64 safe. Ties are broken by slot index, so the
    choice depends on agent i's own row only.

    Parameters
    ----------
    b : ndarray, shape (M, K)
    valid : ndarray of bool, shape (M, K)
    lam, h : float
        lambda > 0 and h > 0 of the verification function g_R.
    max_neighbours : int
        m, the cap on the neighbours that form relations.
    """
    n_agents, k_slots = b.shape
    contact = np.any(valid & (b <= 0.0), axis=1)
    dlog_full = np.zeros_like(b)
    m = min(max_neighbours, k_slots)
    if m == 0:
        return CollisionValue(np.zeros(n_agents), dlog_full, contact)
    sort_key = np.where(valid, b, np.inf)
    slots = np.argsort(sort_key, axis=1, kind="stable")[:, :m]  # (M, m)
    rows = np.arange(n_agents)[:, None]
    b_s = b[rows, slots]
    v_s = valid[rows, slots] & (b_s > 0.0)
    tables = _relation_tables(m)
    mem, same = tables.membership, tables.same_level_other
    # A relation exists only if all its members are valid neighbours.
    n_members = mem.sum(axis=1)
    rel_valid = (v_s.astype(float) @ mem.T) == n_members[None, :]  # (M, nR)
    b_masked = np.where(v_s, b_s, 0.0)
    b_rel = b_masked @ mem.T  # (M, nR)
    b_rel_safe = np.where(rel_valid, b_rel, 1.0)
    log_b_rel = np.where(rel_valid, np.log(b_rel_safe), 0.0)
    log_b_comp = log_b_rel @ same.T  # log B_Rc, (M, nR)
    s = np.exp(log_b_comp / h)
    denom = b_rel_safe + s
    g = b_rel_safe + lam * b_rel_safe / denom
    log_g = np.sum(np.where(rel_valid, np.log(g), 0.0), axis=1)
    # d log g_R / d b_R and d log g_R / d s_R
    dg_db = (1.0 + lam * s / denom**2) / g
    dg_ds = -(lam * b_rel_safe / denom**2) / g
    inv_b = np.where(rel_valid, 1.0 / b_rel_safe, 0.0)
    # d s_R / d b_j = (s_R / h) * sum_{R' other, same level, j in R'} 1 / b_R'
    ds_db = (s / h)[:, :, None] * np.einsum("rq,mq,qj->mrj", same, inv_b, mem)
    contrib = dg_db[:, :, None] * mem[None, :, :] + dg_ds[:, :, None] * ds_db
    dlog_slots = np.sum(np.where(rel_valid[:, :, None], contrib, 0.0), axis=1)  # (M, m)
    dlog_slots = np.where(v_s, dlog_slots, 0.0)
    dlog_full[rows, slots] = dlog_slots
    return CollisionValue(log_g, dlog_full, contact)
