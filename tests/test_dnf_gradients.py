"""Analytic gradients of Phi_i against central differences (docs/dnf-math.md).

For each form of G_i, with and without a sensing radius, at least 1,000 random
configurations: d Phi_i / d q_i and d Phi_i / d q_j for every neighbour.
Error measure: |analytic - central difference| / max(|grad_i Phi_i|, 1e-3),
which is a relative error wherever the gradient is not tiny.
"""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.planners.dnf.potential import PotentialParams, evaluate_potential
from tests.dnf_cases import Configuration, potential_params, random_configurations

N_CONFIGURATIONS = 1200
N_NEIGHBOURS = 4
STEP = 1e-6  # central-difference step [workspace radii]
REL_TOL = 1e-6  # required relative agreement
GRAD_FLOOR = 1e-3  # below this gradient norm the error is taken as absolute


def _phi(c: Configuration, params: PotentialParams, q=None, q_nbr=None) -> np.ndarray:
    return evaluate_potential(
        c.q if q is None else q,
        c.r,
        c.q_goal,
        c.goal_dir,
        c.q_nbr if q_nbr is None else q_nbr,
        c.r_nbr,
        c.valid,
        params,
    ).phi


CASES = [
    pytest.param(potential_params(collision_form="product"), id="product"),
    pytest.param(
        potential_params(collision_form="product", sensing_radius=0.5, X=0.3), id="product-sensing"
    ),
    pytest.param(potential_params(collision_form="relations"), id="relations"),
    pytest.param(
        potential_params(collision_form="relations", sensing_radius=0.5, X=0.3),
        id="relations-sensing",
    ),
    pytest.param(
        potential_params(
            collision_form="product", f_form="quintic", workspace_form="smooth", k=4.0
        ),
        id="product-quintic-smooth-k4",
    ),
]


@pytest.mark.parametrize("params", CASES)
def test_gradients_match_central_differences(params: PotentialParams) -> None:
    rng = np.random.default_rng(20081)
    c = random_configurations(rng, N_CONFIGURATIONS, N_NEIGHBOURS)
    value = evaluate_potential(c.q, c.r, c.q_goal, c.goal_dir, c.q_nbr, c.r_nbr, c.valid, params)
    regular = ~value.contact & ~value.outside
    assert regular.sum() >= 1000, "too few regular configurations to test"
    scale = np.maximum(np.linalg.norm(value.grad_own, axis=1), GRAD_FLOOR)
    worst = 0.0
    for axis in range(3):
        dq = np.zeros_like(c.q)
        dq[:, axis] = STEP
        fd = (_phi(c, params, q=c.q + dq) - _phi(c, params, q=c.q - dq)) / (2 * STEP)
        err = np.abs(fd - value.grad_own[:, axis]) / scale
        worst = max(worst, float(err[regular].max()))
        for slot in range(N_NEIGHBOURS):
            dn = np.zeros_like(c.q_nbr)
            dn[:, slot, axis] = STEP
            fd = (_phi(c, params, q_nbr=c.q_nbr + dn) - _phi(c, params, q_nbr=c.q_nbr - dn)) / (
                2 * STEP
            )
            err = np.abs(fd - value.grad_nbr[:, slot, axis]) / scale
            worst = max(worst, float(err[regular].max()))
    assert worst <= REL_TOL


def test_invalid_neighbours_have_no_gradient() -> None:
    rng = np.random.default_rng(7)
    c = random_configurations(rng, 200, 5)
    for form in ("product", "relations"):
        value = evaluate_potential(
            c.q,
            c.r,
            c.q_goal,
            c.goal_dir,
            c.q_nbr,
            c.r_nbr,
            c.valid,
            potential_params(collision_form=form),
        )
        assert np.all(value.grad_nbr[~c.valid] == 0.0)


def test_relations_form_is_finite_for_many_neighbours() -> None:
    """G_i is computed in logs: 40 neighbours (the cap keeps 6) neither overflow nor NaN."""
    rng = np.random.default_rng(3)
    c = random_configurations(rng, 50, 40, spread=0.9)
    for form in ("product", "relations"):
        value = evaluate_potential(
            c.q,
            c.r,
            c.q_goal,
            c.goal_dir,
            c.q_nbr,
            c.r_nbr,
            np.ones_like(c.valid),
            potential_params(collision_form=form),
        )
        assert np.all(np.isfinite(value.phi))
        assert np.all(np.isfinite(value.grad_own))
        assert np.all(np.isfinite(value.grad_nbr))
