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


def _jsbsim_scenarios() -> list[Path]:
    paths = sorted(scenarios_dir().glob("*.toml"))
    return [
        p
        for p in paths
        if load_scenario(p).simulation.model == "jsbsim" and p.stem != "seed_4agents_c172p"
    ]


@pytest.mark.parametrize("path", _jsbsim_scenarios(), ids=lambda p: p.stem)
def test_shipped_6dof_scenario_is_safe_and_every_aircraft_is_captured(path: Path) -> None:
    scenario = load_scenario(path)
    result = Simulation(scenario).run()
    assert result.status == "ok", result.reason
    pairs = summarise_pairs(scenario, result.t_s, result.position_m, result.active)
    assert not pairs["violated"].any(), pairs.to_string()
    assert np.isfinite(result.captured_at_s).all(), result.captured_at_s
    assert (result.captured_at_s <= scenario.simulation.duration_s).all()


def test_seed_4agents_c172p_compare(tmp_path: Path) -> None:
    scenario = load_scenario(scenarios_dir() / "seed_4agents_c172p.toml")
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
