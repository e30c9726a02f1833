"""Invariants of Phi_i (eq. 2): range, contact, boundary, goal."""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.planners.dnf.collision import product_form, relations_form, sensing_transform
from atm_dnf.planners.dnf.potential import evaluate_potential, f_term
from atm_dnf.state import forward_unit_vector
from tests.dnf_cases import potential_params, random_configurations

FORMS = ["product", "relations"]
EXACT = 1e-12  # tolerance for values that are 0 or 1 by construction


def _inside(c) -> np.ndarray:
    return np.linalg.norm(c.q, axis=1) + c.r < 1.0


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("sensing", [None, 0.4])
def test_phi_is_in_unit_interval_inside_the_workspace(form: str, sensing: float | None) -> None:
    rng = np.random.default_rng(11)
    c = random_configurations(rng, 5000, 4, spread=0.6)
    params = potential_params(collision_form=form, sensing_radius=sensing)
    value = evaluate_potential(c.q, c.r, c.q_goal, c.goal_dir, c.q_nbr, c.r_nbr, c.valid, params)
    inside = _inside(c)
    assert inside.sum() > 4000
    assert np.all(value.phi[inside] >= 0.0)
    assert np.all(value.phi[inside] <= 1.0 + EXACT)


@pytest.mark.parametrize("form", FORMS)
def test_phi_is_one_on_contact(form: str) -> None:
    q = np.array([[0.1, 0.2, 0.0]])
    r = np.array([0.05])
    # neighbour exactly touching (distance = r_i + r_j), then overlapping
    for distance in (0.1, 0.07):
        q_nbr = (q + np.array([distance, 0.0, 0.0]))[:, None, :]
        value = evaluate_potential(
            q,
            r,
            np.zeros((1, 3)),
            forward_unit_vector(np.zeros(1), np.zeros(1)),
            q_nbr,
            np.array([[0.05]]),
            np.array([[True]]),
            potential_params(collision_form=form),
        )
        assert value.contact[0]
        assert value.phi[0] == pytest.approx(1.0, abs=EXACT)
        assert np.all(value.grad_own == 0.0)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("workspace_form", ["paper", "smooth"])
def test_phi_is_one_on_the_boundary(form: str, workspace_form: str) -> None:
    rng = np.random.default_rng(5)
    direction = rng.normal(size=(100, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    r = np.full(100, 0.05)
    q = direction * (1.0 - r)[:, None]  # sphere touches the boundary from inside
    goal = rng.uniform(-0.3, 0.3, (100, 3))
    value = evaluate_potential(
        q,
        r,
        goal,
        forward_unit_vector(np.zeros(100), np.zeros(100)),
        np.full((100, 1, 3), 0.0) - 0.2,
        np.full((100, 1), 0.05),
        np.ones((100, 1), dtype=bool),
        potential_params(collision_form=form, workspace_form=workspace_form),
    )
    assert np.allclose(value.phi, 1.0, atol=1e-9)


def test_phi_is_held_at_one_beyond_the_boundary_with_an_inward_descent() -> None:
    """The paper's agent 2 starts with its sphere crossing the boundary."""
    q = np.array([[0.0, -0.9, -0.4]])
    value = evaluate_potential(
        q,
        np.array([0.05]),
        np.array([[0.0, 0.9, 0.2]]),
        forward_unit_vector(np.zeros(1), np.array([np.pi / 2])),
        np.array([[[0.9, 0.0, 0.0]]]),
        np.array([[0.05]]),
        np.array([[True]]),
        potential_params(),
    )
    assert value.outside[0]
    assert value.phi[0] == pytest.approx(1.0, abs=EXACT)
    descent = -value.grad_own[0]
    assert np.dot(descent, -q[0]) > 0.0  # points back inside


@pytest.mark.parametrize("form", FORMS)
def test_phi_is_zero_at_the_goal(form: str) -> None:
    rng = np.random.default_rng(9)
    c = random_configurations(rng, 500, 3, spread=0.5)
    # neighbours far enough that G > X (product: 0.8^3 > 0.05), so f = 0 at the goal
    q_nbr = c.q[:, None, :] + np.array([[0.9, 0.0, 0.0], [0.0, 0.9, 0.0], [0.0, 0.0, 0.9]])
    value = evaluate_potential(
        c.q,
        c.r,
        c.q,
        c.goal_dir,
        q_nbr,
        c.r_nbr,
        np.ones((500, 3), dtype=bool),
        potential_params(collision_form=form),
    )
    far = ~value.outside
    assert np.all(value.phi[far] == 0.0)
    assert np.allclose(value.grad_own[far], 0.0, atol=EXACT)


@pytest.mark.parametrize("form", ["cubic", "quintic"])
def test_f_term_ends(form: str) -> None:
    g = np.array([0.0, 0.05, 0.2])
    f, df = f_term(g, X=0.05, Y=0.05, form=form)
    assert f[0] == pytest.approx(0.05)
    assert f[1] == pytest.approx(0.0, abs=EXACT) and f[2] == 0.0
    assert df[0] == pytest.approx(0.0, abs=EXACT) and df[1] == pytest.approx(0.0, abs=EXACT)


def test_sensing_transform_is_one_beyond_and_continuous_at_the_edge() -> None:
    r = np.array([0.05])
    r_nbr = np.array([[0.05, 0.05, 0.05]])
    beta_s = 0.4**2 - 0.1**2
    beta = np.array([[beta_s * (1 - 1e-9), beta_s, 2 * beta_s]])
    b, db = sensing_transform(beta, r, r_nbr, 0.4)
    assert b[0, 0] == pytest.approx(1.0, abs=1e-9)
    assert b[0, 1] == 1.0 and b[0, 2] == 1.0
    assert db[0, 0] == pytest.approx(0.0, abs=1e-9) and db[0, 2] == 0.0


def test_relations_form_with_one_neighbour_matches_its_definition() -> None:
    """One neighbour: one relation, no others of its level, B_Rc = 1: g = b + lambda b / (b + 1)."""
    b = np.array([[0.3]])
    value = relations_form(b, np.array([[True]]), lam=2.0, h=1.0, max_neighbours=6)
    expected = 0.3 + 2.0 * 0.3 / (0.3 + 1.0)
    assert np.exp(value.log_g[0]) == pytest.approx(expected, rel=1e-12)
    prod = product_form(b, np.array([[True]]))
    assert np.exp(prod.log_g[0]) == pytest.approx(0.3, rel=1e-12)
