"""The compiled DNF kernels against the numpy oracle, on every variant of the schema.

Each variant (collision form x sensing radius x f form x workspace term x speed
policy: 32) is evaluated on 1,200 random agents with up to 6 neighbour slots
each. The oracle (:func:`atm_dnf.planners.dnf.control.dnf_commands`) sees dense
slots with invalid ones among them; the kernel sees CSR lists of the valid
slots only. The configurations include contacts, agents beyond the workspace
boundary, agents near their goal, agents without neighbours, stationary
neighbours, rows where the speed guard clips u and rows that do not move at
all; each category is counted and required.

Tolerances (rounding differs: numba compiles loops where numpy uses pairwise
sums, SIMD transcendental functions and BLAS):

* u, Phi_i, V_i: relative 1e-12 (measured worst over the 32 variants: u
  1.6e-13, Phi 1.7e-13, V 2.4e-13);
* P_i = J_i^T grad Phi_i: 1e-12 relative to |grad Phi_i| (P_i itself is a
  dot product that may cancel; measured worst 1.3e-13 of |grad|);
* omega: 1e-7 rad/s, relative above 1 rad/s (|omega| up to 509 rad/s
  occurs here, where the reference is ill-conditioned: the central difference
  of d/dt phi_nh divides rounding of 1e-16 by its 1e-6 step). Measured worst
  1.0e-8;
* guard and contact flags identical.
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.planners.dnf import kernels
from atm_dnf.planners.dnf.control import NormalisedInputs, dnf_commands
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.dnf.potential import evaluate_potential
from atm_dnf.planners.observation import Observation
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import forward_unit_vector

N_CONFIGURATIONS = 1200  # agents per variant
N_SLOTS = 6  # neighbour slots per agent
REL_TOL = 1e-12  # u, Phi, V, and P relative to |grad Phi|
OMEGA_TOL = 1e-7  # [rad/s], relative above 1 rad/s
MIN_PER_CATEGORY = 20  # of each kind of configuration, per variant

VARIANTS = [
    pytest.param(form, sensing, f_form, workspace, policy, id="-".join(ids))
    for form, sensing, f_form, workspace, policy in itertools.product(
        ["product", "relations"],
        [None, 0.5],
        ["cubic", "quintic"],
        ["paper", "smooth"],
        ["paper", "flyable"],
    )
    for ids in [
        [form, "sensing" if sensing else "global", f_form, workspace + "-ws", policy + "-policy"]
    ]
]


def random_inputs(rng: np.random.Generator, m: int, k: int) -> NormalisedInputs:
    """M agents with K neighbour slots, in workspace-radius units (module docstring)."""
    q = rng.uniform(-0.7, 0.7, (m, 3))
    beyond = rng.random(m) < 0.1  # centres outside the workspace
    q[beyond] *= (1.02 + 0.2 * rng.random((int(beyond.sum()), 1))) / np.linalg.norm(
        q[beyond], axis=1, keepdims=True
    )
    goal = rng.uniform(-0.6, 0.6, (m, 3))
    near = rng.random(m) < 0.3  # near the goal: the smoothing of (5)
    goal[near] = q[near] + rng.normal(scale=0.02, size=(int(near.sum()), 3))
    q_nbr = rng.uniform(-0.7, 0.7, (m, k, 3))
    close = rng.random((m, k)) < 0.1  # close neighbours, some in contact
    q_nbr[close] = q[np.nonzero(close)[0]] + rng.normal(scale=0.08, size=(int(close.sum()), 3))
    nbr_angles = rng.uniform(-0.6, 0.6, (m, k, 2))
    nbr_angles[:, :, 1] *= 5.0
    speed = rng.uniform(0.0, 1.0, (m, k))
    still = rng.random(m) < 0.1  # agents whose neighbours all stand still
    speed[still] = 0.0
    speed[rng.random((m, k)) < 0.1] = 0.0
    valid = rng.random((m, k)) > 0.2
    valid[rng.random(m) < 0.05] = False  # no neighbour at all
    return NormalisedInputs(
        q=q,
        r=rng.uniform(0.02, 0.06, m),
        angles=np.column_stack(
            [rng.uniform(-0.5, 0.5, m), rng.uniform(-0.6, 0.6, m), rng.uniform(-3, 3, m)]
        ),
        q_goal=goal,
        goal_angles=np.column_stack([rng.uniform(-0.4, 0.4, m), rng.uniform(-3, 3, m)]),
        q_nbr=q_nbr,
        r_nbr=rng.uniform(0.02, 0.06, (m, k)),
        v_nbr=speed[:, :, None] * forward_unit_vector(nbr_angles[:, :, 0], nbr_angles[:, :, 1]),
        valid=valid,
    )


def as_observation(x: NormalisedInputs, lo: np.ndarray, hi: np.ndarray) -> Observation:
    """The valid slots of ``x`` as CSR neighbour lists (a 1 m world: units unchanged)."""
    rows, cols = np.nonzero(x.valid)
    m = x.q.shape[0]
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=m), out=indptr[1:])
    return Observation(
        position_m=x.q,
        orientation_rad=x.angles,
        speed_mps=np.zeros(m),
        radius_m=x.r,
        goal_m=x.q_goal,
        goal_attitude_rad=x.goal_angles,
        nbr_indptr=indptr,
        nbr_track=cols.astype(np.int64),
        nbr_position_m=x.q_nbr[rows, cols],
        nbr_velocity_mps=x.v_nbr[rows, cols],
        nbr_radius_m=x.r_nbr[rows, cols],
        min_speed_mps=lo,
        max_speed_mps=hi,
    )


def _planner(form, sensing, f_form, workspace, policy) -> DNFPlanner:
    params = PlannerParams(
        collision_form=form,
        sensing_radius_m=sensing,
        X=0.3 if sensing else PlannerParams().X,
        f_form=f_form,
        workspace_form=workspace,
    )
    return DNFPlanner.from_params(params, 1.0, policy)


@pytest.mark.parametrize(("form", "sensing", "f_form", "workspace", "policy"), VARIANTS)
def test_kernel_agrees_with_the_numpy_oracle(form, sensing, f_form, workspace, policy) -> None:
    rng = np.random.default_rng(2024)
    m = N_CONFIGURATIONS
    x = random_inputs(rng, m, N_SLOTS)
    planner = _planner(form, sensing, f_form, workspace, policy)
    flyable = policy == "flyable"
    lo, hi = rng.uniform(0.1, 0.3, m), rng.uniform(0.5, 0.9, m)
    lo[::7], hi[::11] = np.nan, np.nan  # no envelope: 0 and infinity
    lo_n, hi_n = np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(hi), hi, np.inf)
    oracle = dnf_commands(
        x,
        planner.potential,
        planner.gains,
        forward_only=flyable,
        speed_bounds=(lo_n, hi_n) if flyable else None,
    )
    u_mps, omega, diag = planner.diagnostics(as_observation(x, lo, hi))

    goal_dir = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    grad = evaluate_potential(
        x.q, x.r, x.q_goal, goal_dir, x.q_nbr, x.r_nbr, x.valid, planner.potential
    ).grad_own
    norm = np.linalg.norm(x.q, axis=1)
    moving = np.linalg.norm(oracle.reference_rate, axis=1) > 0.0
    categories = {
        "contact": int(oracle.contact.sum()),
        "beyond the boundary": int(np.count_nonzero(norm + x.r >= 1.0)),
        "guard": int(oracle.guard_active.sum()),
        "no neighbour": int(np.count_nonzero(~x.valid.any(axis=1))),
        "near the goal": int(np.count_nonzero(np.linalg.norm(x.q - x.q_goal, axis=1) < 0.05)),
        "not moving (rate 0)": int(np.count_nonzero(~moving)),
    }
    assert min(categories.values()) >= MIN_PER_CATEGORY, categories

    def rel(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))

    u_oracle = oracle.u * planner.world_radius_m
    if flyable:
        u_oracle = np.clip(u_oracle, lo_n, hi_n)
    assert rel(diag[kernels.D_U], oracle.u) <= REL_TOL
    assert rel(u_mps, u_oracle) <= REL_TOL
    assert rel(diag[kernels.D_PHI], oracle.phi) <= REL_TOL
    assert rel(diag[kernels.D_V], oracle.lyapunov_terms) <= REL_TOL
    p_err = np.abs(diag[kernels.D_P] - oracle.p_along_gradient)
    assert np.all(p_err <= REL_TOL * np.linalg.norm(grad, axis=1))
    assert np.max(np.abs(omega - oracle.omega) / np.maximum(np.abs(oracle.omega), 1.0)) <= OMEGA_TOL
    assert np.array_equal(diag[kernels.D_GUARD] != 0.0, oracle.guard_active)
    assert np.array_equal(diag[kernels.D_CONTACT] != 0.0, oracle.contact)


@pytest.mark.parametrize("form", ["product", "relations"])
@pytest.mark.parametrize("sensing", [None, 0.5])
def test_potential_kernel_agrees_with_the_oracle_gradients(form: str, sensing) -> None:
    rng = np.random.default_rng(7)
    x = random_inputs(rng, N_CONFIGURATIONS, N_SLOTS)
    planner = _planner(form, sensing, "cubic", "paper", "paper")
    goal_dir = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    oracle = evaluate_potential(
        x.q, x.r, x.q_goal, goal_dir, x.q_nbr, x.r_nbr, x.valid, planner.potential
    )
    obs = as_observation(x, x.r, x.r)
    m, e = obs.n_agents, obs.n_entries
    phi, grad_own, grad_nbr = np.empty(m), np.empty((m, 3)), np.empty((e, 3))
    contact, outside = np.empty(m, dtype=np.bool_), np.empty(m, dtype=np.bool_)
    kernels.potential_kernel(
        x.q, x.r, x.q_goal, goal_dir, obs.nbr_indptr, obs.nbr_position_m, obs.nbr_radius_m,
        planner._fp, planner._ip, phi, grad_own, grad_nbr, contact, outside,
    )  # fmt: skip
    rows, cols = np.nonzero(x.valid)
    scale = np.linalg.norm(oracle.grad_own, axis=1)
    np.testing.assert_allclose(phi, oracle.phi, rtol=REL_TOL, atol=0.0)
    assert np.all(np.abs(grad_own - oracle.grad_own).max(axis=1) <= REL_TOL * scale)
    nbr_scale = np.linalg.norm(oracle.grad_nbr[rows, cols], axis=1)
    assert np.all(np.abs(grad_nbr - oracle.grad_nbr[rows, cols]).max(axis=1) <= REL_TOL * nbr_scale)
    assert np.array_equal(contact, oracle.contact) and np.array_equal(outside, oracle.outside)


def test_relation_tables_follow_itertools_combinations() -> None:
    masks, levels, offsets = kernels.relation_tables(6)
    for m in range(1, 7):
        expected = [
            sum(1 << t for t in c)
            for level in range(1, m + 1)
            for c in itertools.combinations(range(m), level)
        ]
        rows = slice(offsets[m], offsets[m + 1])
        assert masks[rows].tolist() == expected
        assert levels[rows].tolist() == [bin(mask).count("1") for mask in expected]


_SHORT_RUN = """
import dataclasses, json, sys
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
sc = load_scenario(scenarios_dir() / sys.argv[1])
sim = dataclasses.replace(sc.simulation, duration_s=0.02, log_hz=sc.simulation.physics_hz)
planner = dataclasses.replace(sc.planner, resolver=sys.argv[2])
r = Simulation(dataclasses.replace(sc, simulation=sim, planner=planner)).run()
print(json.dumps({"status": r.status, "position": r.position_m.tolist(), "u": r.u_mps.tolist()}))
"""
NO_JIT_TOL = 1e-9  # [m], [m/s]: compiled and interpreted arithmetic may differ in the last bits


@pytest.mark.parametrize(
    ("scenario", "resolver"),
    [
        ("seed_4agents.toml", "dnf"),
        ("relations_3agents.toml", "dnf"),
        ("headon_2agents.toml", "mvp"),
        ("headon_2agents.toml", "none"),
    ],
)
def test_everything_runs_with_numba_jit_disabled(scenario: str, resolver: str) -> None:
    root = Path(__file__).resolve().parent.parent
    runs = {}
    for disabled in ("1", "0"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disabled}
        done = subprocess.run(
            [sys.executable, "-c", _SHORT_RUN, scenario, resolver],
            capture_output=True,
            text=True,
            env=env,
            cwd=root,
            timeout=600,
            check=True,
        )
        runs[disabled] = json.loads(done.stdout)
    assert runs["1"]["status"] == runs["0"]["status"] == "ok"
    for key in ("position", "u"):
        diff = np.abs(np.asarray(runs["1"][key]) - np.asarray(runs["0"][key]))
        assert diff.max() <= NO_JIT_TOL, key


def test_planner_parameters_select_the_variant() -> None:
    planner = DNFPlanner.from_params(
        replace(PlannerParams(), collision_form="relations", f_form="quintic"), 2.0, "flyable"
    )
    assert planner._ip[kernels.I_RELATIONS] == 1 and planner._ip[kernels.I_QUINTIC] == 1
    assert planner._ip[kernels.I_FORWARD_ONLY] == 1
    assert planner._fp[kernels.F_SCALE] == 0.5 and planner._fp[kernels.F_RADIUS] == 2.0
    with pytest.raises(ValueError, match="collision_form"):
        DNFPlanner.from_params(replace(PlannerParams(), collision_form="sum"), 1.0, "paper")
