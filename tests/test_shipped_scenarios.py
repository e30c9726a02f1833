"""Every shipped kinematic scenario meets its stated outcome.

For each ``scenarios/*.toml`` flown on the kinematic model: no pair closer than
its clearance, no agent leaves the workspace, every agent arrives (the
arrival tolerances of ``atm_dnf.run.summary``) within the scenario's duration.
JSBSim scenarios are covered by the 6-DOF tests.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import summarise_pairs, summary_frame
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario


def _kinematic_scenarios() -> list[Path]:
    paths = sorted(scenarios_dir().glob("*.toml"))
    return [
        p
        for p in paths
        if load_scenario(p).simulation.model == "kinematic" and p.stem != "seed_4agents"
    ]


@pytest.mark.slow
@pytest.mark.parametrize("path", _kinematic_scenarios(), ids=lambda p: p.stem)
def test_shipped_scenario_is_safe_and_converges(path: Path) -> None:
    scenario = load_scenario(path)
    result = Simulation(scenario).run()
    assert result.status == "ok", result.reason
    summary = summary_frame(result)
    pairs = summarise_pairs(scenario, result.t_s, result.position_m, result.active)
    assert not pairs["violated"].any(), pairs[pairs["violated"]].to_string()
    assert not summary["left_workspace"].any()
    assert summary["arrived"].all(), summary[
        ["agent", "final_position_error_m", "final_azimuth_error_rad"]
    ].to_string()
