"""The lean per-tick planner path: batched displaced evaluations and the reference rate.

* d/dt phi^_nh (``ControlOutput.reference_rate``) against a plain, independent
  finite difference: the references recomputed here from
  :func:`evaluate_potential` at states moved along the flow, differenced with
  two larger steps and Richardson-extrapolated;
* :func:`potential_terms` on a (2, M) leading shape equals two (M,) evaluations.
"""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.planners.dnf.control import NormalisedInputs, dnf_commands
from atm_dnf.planners.dnf.potential import (
    PotentialParams,
    evaluate_potential,
    potential_context,
    potential_terms,
)
from atm_dnf.state import forward_unit_vector, wrap_angle
from tests.dnf_cases import default_gains, potential_params

# |planner rate - independent rate| / max(|independent rate|, 1), per agent. The
# planner's difference (largest displacement 1e-6 radii) has a truncation error of
# about 1e-12 and a rounding error of 1e-10 to 1e-8 (1e-16 in the references,
# divided by the step and amplified where the gradient is ill-conditioned); the
# reference is extrapolated from steps of 1e-5 and 5e-6 radii. Measured worst: 1.2e-8.
RATE_TOL = 1e-7
# With a sensing radius the neighbours beyond it are held still and do not size the
# step, so an agent whose neighbours are all beyond it steps 1e-6 radii along its own
# motion (before, the unrelated speed of a far neighbour shrank its step): a truncation
# error O((1e-6 radii x curvature)^2). Measured worst 1.43e-7 (product-sensing, an
# agent at 0.024 radii/s whose reference turns at 30 rad/s).
RATE_TOL_SENSING = 2e-7
REFERENCE_STEP = 1e-5  # [workspace radii]
# Rows where the reference itself is not determined (its two steps disagree by more
# than this: a kink of f at G = X or of the smoothing at rho = eps within the step)
# are not compared.
REFERENCE_SPREAD = 1e-6
MIN_COMPARED = 250  # of 300 agents

CASES = [
    pytest.param(potential_params(), False, id="product"),
    pytest.param(potential_params(sensing_radius=0.5, X=0.3), False, id="product-sensing"),
    pytest.param(potential_params(collision_form="relations"), False, id="relations"),
    pytest.param(
        potential_params(collision_form="relations", sensing_radius=0.5, X=0.3),
        True,
        id="relations-sensing-flyable",
    ),
    pytest.param(
        potential_params(f_form="quintic", workspace_form="smooth", k=4.0),
        True,
        id="product-quintic-smooth-k4-flyable",
    ),
]


def _inputs(rng: np.random.Generator, m: int, k: int) -> NormalisedInputs:
    q = rng.uniform(-0.6, 0.6, (m, 3))
    goal = rng.uniform(-0.6, 0.6, (m, 3))
    near = rng.random(m) < 0.3  # some agents close to their goal (the smoothing of (5))
    goal[near] = q[near] + rng.normal(scale=0.02, size=(int(near.sum()), 3))
    nbr_angles = rng.uniform(-0.6, 0.6, (m, k, 2))
    nbr_angles[:, :, 1] *= 5.0
    v_nbr = rng.uniform(0.0, 1.0, (m, k))[:, :, None] * forward_unit_vector(
        nbr_angles[:, :, 0], nbr_angles[:, :, 1]
    )
    return NormalisedInputs(
        q=q,
        r=rng.uniform(0.02, 0.06, m),
        angles=np.column_stack(
            [rng.uniform(-0.5, 0.5, m), rng.uniform(-0.6, 0.6, m), rng.uniform(-3, 3, m)]
        ),
        q_goal=goal,
        goal_angles=np.column_stack([rng.uniform(-0.4, 0.4, m), rng.uniform(-3, 3, m)]),
        q_nbr=rng.uniform(-0.6, 0.6, (m, k, 3)),
        r_nbr=rng.uniform(0.02, 0.06, (m, k)),
        v_nbr=v_nbr,
        valid=rng.random((m, k)) > 0.2,
    )


def _references(grad: np.ndarray, s: np.ndarray, goal_angles: np.ndarray, eps: float):
    """(4a), (4b), (5) written out plainly: elevation and azimuth references, (M, 2)."""
    gx, gy, gz = grad[:, 0], grad[:, 1], grad[:, 2]
    rho3 = np.sqrt(gx**2 + gy**2)
    rho2 = np.sqrt(gx**2 + gy**2 + gz**2)
    out = []
    for phi_nh, phi_d, rho in (
        (np.arctan2(-s * gz, rho3), goal_angles[:, 0], rho2),
        (np.arctan2(s * gy, s * gx), goal_angles[:, 1], rho3),
    ):
        t = np.minimum(rho / eps, 1.0)
        weight = 3.0 * t**2 - 2.0 * t**3
        out.append(wrap_angle(phi_d + weight * wrap_angle(phi_nh - phi_d)))
    return np.column_stack(out)


@pytest.mark.parametrize(("params", "forward_only"), CASES)
def test_reference_rate_matches_an_independent_finite_difference(
    params: PotentialParams, forward_only: bool
) -> None:
    rng = np.random.default_rng(404)
    x = _inputs(rng, 300, 4)
    gains = default_gains()
    bounds = (np.full(300, 0.2), np.full(300, 0.9)) if forward_only else None
    out = dnf_commands(x, params, gains, forward_only=forward_only, speed_bounds=bounds)
    u = out.u if bounds is None else np.clip(out.u, *bounds)

    goal_dir = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    own_dir = forward_unit_vector(x.angles[:, 1], x.angles[:, 2])
    p = np.sum(goal_dir * (x.q - x.q_goal), axis=1)
    s = -np.ones(300) if forward_only else np.where(p >= 0.0, 1.0, -1.0)
    v_nbr = np.where(x.valid[:, :, None], x.v_nbr, 0.0)

    def refs_at(t: float) -> tuple[np.ndarray, np.ndarray]:
        value = evaluate_potential(
            x.q + t * u[:, None] * own_dir,
            x.r,
            x.q_goal,
            goal_dir,
            x.q_nbr + t * v_nbr,
            x.r_nbr,
            x.valid,
            params,
        )
        return _references(value.grad_own, s, x.goal_angles, gains.eps), value.contact

    def central(t: float) -> tuple[np.ndarray, np.ndarray]:
        (ahead, c1), (behind, c2) = refs_at(t), refs_at(-t)
        return wrap_angle(ahead - behind) / (2.0 * t), c1 | c2

    coarse, contact_coarse = central(REFERENCE_STEP)
    fine, contact_fine = central(REFERENCE_STEP / 2.0)
    reference = (4.0 * fine - coarse) / 3.0  # Richardson: O(t^4)
    scale = np.maximum(np.abs(reference), 1.0)
    spread = np.max(np.abs(fine - coarse) / scale, axis=1)
    compared = (spread < REFERENCE_SPREAD) & ~contact_coarse & ~contact_fine & ~out.contact
    assert compared.sum() >= MIN_COMPARED
    err = np.max(np.abs(out.reference_rate - reference) / scale, axis=1)
    tol = RATE_TOL if params.sensing_radius is None else RATE_TOL_SENSING
    assert np.max(err[compared]) <= tol


@pytest.mark.parametrize("form", ["product", "relations"])
@pytest.mark.parametrize("sensing", [None, 0.5])
def test_displaced_pair_equals_two_separate_evaluations(form: str, sensing: float | None) -> None:
    rng = np.random.default_rng(12)
    x = _inputs(rng, 40, 5)
    params = potential_params(collision_form=form, sensing_radius=sensing, X=0.3)
    goal_dir = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    ctx = potential_context(x.r, x.q_goal, goal_dir, x.r_nbr, x.valid, params)
    dq = rng.normal(scale=1e-3, size=(2, 40, 3))
    dqn = rng.normal(scale=1e-3, size=(2, 40, 5, 3))
    pair = potential_terms(x.q + dq, x.q_nbr + dqn, ctx, params, full=True)
    for row in range(2):
        alone = potential_terms(x.q + dq[row], x.q_nbr + dqn[row], ctx, params, full=True)
        assert alone.phi is not None and pair.phi is not None
        np.testing.assert_allclose(pair.phi[row], alone.phi, rtol=1e-15, atol=0.0)
        np.testing.assert_allclose(pair.grad_own[row], alone.grad_own, rtol=1e-14, atol=1e-300)
        assert np.array_equal(pair.contact[row], alone.contact)
