"""The paper's Section V (scenarios/seed_4agents.toml) reproduced end to end.

Claims checked (paper, Section V and Figs. 4-7):

* every pairwise centre distance stays above the clearance 2r = 0.1 throughout;
* every agent ends within 0.02 of its goal position and within 10 degrees of its
  goal elevation and azimuth within the 20 s of the scenario;
* the Lyapunov function V of eq. (6) does not increase wherever the proof's
  assumptions hold: on every 1 ms interval in which no agent's speed guard
  (P_i -> 0) was active and no agent crossed its goal plane within
  CROSSING_WINDOW_STEPS steps (sgn(p_i) constant; the references phi_nh jump
  at a crossing and V may rise for a few steps while the orientations follow).
  The tolerance is the integration tolerance V_TOL. The test also bounds how
  much of the run those exceptions cover, and checks every step of the
  approach, from the last guard step to the first goal-plane crossing.

From about 7.9 s the agents sit at their goals and chatter across their goal
planes (13,775 crossings over the run with the compiled planner, measured by
atm_dnf.run.monitors).
Excluding only the crossing steps themselves made the test depend on
rounding: changing the finite-difference step of d/dt phi_nh by a relative
1e-6 moved a crossing and let V rise by 1.1e-4 two steps after it. With the
window, relative changes of -3e-7 to 3e-6 all pass (largest clean increase
-1e-8, measured).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import write_run_folder
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.state import forward_unit_vector, wrap_angle

CLEARANCE = 0.1  # [m] 2 r of the paper
POSITION_TOL = 0.02  # [m] final distance to the goal
ANGLE_TOL_DEG = 10.0  # final elevation and azimuth error
V_TOL = 1e-9  # integration tolerance on V increases over one 1 ms step
CROSSING_WINDOW_STEPS = 5  # steps excepted on each side of a goal-plane crossing
MAX_EXCEPTED_FRACTION = 0.65  # guard steps and crossing windows (measured: 0.55-0.59)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def seed_run() -> RunResult:
    scenario = load_scenario(scenarios_dir() / "seed_4agents.toml")
    sim = dataclasses.replace(scenario.simulation, log_hz=scenario.simulation.physics_hz)
    return Simulation(dataclasses.replace(scenario, simulation=sim)).run()


def test_run_completes(seed_run: RunResult) -> None:
    assert seed_run.status == "ok", seed_run.reason
    assert seed_run.t_s[-1] == pytest.approx(20.0)


def test_no_pair_comes_closer_than_the_clearance(seed_run: RunResult) -> None:
    pos = seed_run.position_m
    for a in range(4):
        for b in range(a + 1, 4):
            assert np.min(np.linalg.norm(pos[:, a] - pos[:, b], axis=1)) > CLEARANCE


def test_every_agent_converges_in_position_and_direction(seed_run: RunResult) -> None:
    sc = seed_run.scenario
    goal = np.array([a.goal_m for a in sc.agents])
    goal_att = np.array([a.goal_attitude_rad for a in sc.agents])
    final = seed_run.position_m[-1]
    assert np.all(np.linalg.norm(final - goal, axis=1) <= POSITION_TOL)
    el_err = np.degrees(seed_run.orientation_rad[-1, :, 1] - goal_att[:, 0])
    az_err = np.degrees(wrap_angle(seed_run.orientation_rad[-1, :, 2] - goal_att[:, 1]))
    assert np.all(np.abs(el_err) <= ANGLE_TOL_DEG)
    assert np.all(np.abs(az_err) <= ANGLE_TOL_DEG)


def test_lyapunov_function_does_not_increase_where_the_proof_applies(seed_run: RunResult) -> None:
    sc = seed_run.scenario
    goal = np.array([a.goal_m for a in sc.agents])
    goal_att = np.array([a.goal_attitude_rad for a in sc.agents])
    goal_dir = forward_unit_vector(goal_att[:, 0], goal_att[:, 1])
    p_sign = np.einsum("tnc,nc->tn", seed_run.position_m - goal[None], goal_dir) >= 0.0
    crossed = np.any(p_sign[1:] != p_sign[:-1], axis=1)
    near_crossing = crossed.copy()
    for shift in range(1, CROSSING_WINDOW_STEPS + 1):
        near_crossing[shift:] |= crossed[:-shift]
        near_crossing[:-shift] |= crossed[shift:]
    guarded = np.any(seed_run.guard_active[1:] | seed_run.guard_active[:-1], axis=1)
    clean = ~near_crossing & ~guarded
    dv = np.diff(seed_run.lyapunov)
    assert np.mean(~clean) <= MAX_EXCEPTED_FRACTION
    assert np.max(dv[clean]) <= V_TOL
    # The approach, from the last guard step to the first crossing window, has no
    # exception at all and is over a quarter of the run (measured: 0.7 s to 7.9 s).
    approach = slice(np.flatnonzero(guarded)[-1] + 1, np.flatnonzero(near_crossing)[0])
    assert approach.stop - approach.start > 0.25 * len(dv)
    assert np.max(dv[approach]) <= V_TOL
    assert seed_run.lyapunov[-1] < 0.02 * seed_run.lyapunov[0]


def test_guard_activations_are_counted_and_stop_early(seed_run: RunResult) -> None:
    assert np.all(seed_run.guard_activations > 0)
    last_guard = seed_run.t_s[np.flatnonzero(np.any(seed_run.guard_active, axis=1))[-1]]
    assert last_guard < 5.0  # [s] only in the initial conflict


def test_run_folder_has_the_contract_columns(seed_run: RunResult, tmp_path) -> None:
    folder = write_run_folder(seed_run, tmp_path / "run")
    states = pd.read_csv(folder / "states.csv")
    required = (
        "t_s agent x_m y_m z_m bank_rad elevation_rad azimuth_rad u_mps omega_bank_radps "
        "omega_elevation_radps omega_azimuth_radps phi"
    ).split()
    assert set(required) <= set(states.columns)
    assert len(states) == 4 * len(seed_run.t_s)
    summary = pd.read_csv(folder / "summary.csv")
    assert set(
        "agent arrived arrival_time_s final_position_error_m final_elevation_error_rad "
        "final_azimuth_error_rad min_separation_m path_length_m".split()
    ) <= set(summary.columns)
    assert summary["arrived"].all()
    pairs = pd.read_csv(folder / "pairs.csv")
    assert len(pairs) == 6 and not pairs["violated"].any()
    assert np.allclose(pairs["clearance_m"], CLEARANCE)
    assert np.min(pairs["min_separation_m"]) == pytest.approx(summary["min_separation_m"].min())
    events = pd.read_csv(folder / "events.csv")
    assert list(events.columns) == ["t_s", "agent", "kind", "detail"]
    assert set(events["kind"]) == {"speed_guard"}
