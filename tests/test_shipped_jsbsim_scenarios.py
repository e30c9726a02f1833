"""Every shipped 6-DOF scenario meets the outcome its header states, flown on JSBSim.

For each ``scenarios/*.toml`` with ``model = "jsbsim"``: the run completes, no pair comes
closer than its clearance, and every aircraft is captured within the duration. The seed
scenario (Section V scaled to c172p) goes through ``run_comparison`` as the README's
figure does, and its ``tracking.csv`` must hold finite numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.comparison import run_comparison
from atm_dnf.run.folder import summarise_pairs
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario

pytestmark = pytest.mark.slow


JSBSIM = (
    "crossing_737_A320",
    "crossing_c172p",
    "headon_737",
    "headon_c172p",
    "ring_6_c172p",
    "seed_4agents_c172p",
)
"""The shipped 6-DOF scenarios (named here, loaded inside the tests, so that one bad file
fails its own test and not the collection of this module)."""

COMPARED = "seed_4agents_c172p"  # flown by test_seed_4agents_c172p_compare


def test_the_list_names_every_shipped_jsbsim_scenario() -> None:
    models = {p.stem: load_scenario(p).simulation.model for p in scenarios_dir().glob("*.toml")}
    assert sorted(k for k, model in models.items() if model == "jsbsim") == list(JSBSIM)


@pytest.mark.parametrize("name", sorted(set(JSBSIM) - {COMPARED}))
def test_shipped_6dof_scenario_is_safe_and_every_aircraft_is_captured(name: str) -> None:
    scenario = load_scenario(scenarios_dir() / f"{name}.toml")
    result = Simulation(scenario).run()
    assert result.status == "ok", result.reason
    pairs = summarise_pairs(scenario, result.t_s, result.position_m, result.active)
    assert not pairs["violated"].any(), pairs.to_string()
    assert np.isfinite(result.captured_at_s).all(), result.captured_at_s
    assert (result.captured_at_s <= scenario.simulation.duration_s).all()


def test_seed_4agents_c172p_compare(tmp_path: Path) -> None:
    scenario = load_scenario(scenarios_dir() / f"{COMPARED}.toml")
    outcome = run_comparison(scenario, tmp_path, open_loop=False, plots=False)
    assert outcome.exit_code == 0, outcome.reasons
    for model in ("kinematic", "jsbsim"):
        pairs = pd.read_csv(tmp_path / model / "pairs.csv")
        assert not pairs["violated"].any(), (model, pairs.to_string())
    summary = pd.read_csv(tmp_path / "jsbsim" / "summary.csv")
    assert summary["arrived"].all(), summary.to_string()
    assert (summary["arrival_time_s"] <= scenario.simulation.duration_s).all()
    table = pd.read_csv(outcome.tracking_csv)
    assert len(table) == scenario.n_agents
    numeric = table.drop(columns=["agent"]).astype(float)
    assert np.isfinite(numeric.to_numpy()).all(), table.to_string()
