"""Every shipped kinematic scenario meets its stated outcome.

For each ``scenarios/*.toml`` flown on the kinematic model: no pair closer than
its clearance, no agent leaves the workspace, every agent arrives (the
arrival tolerances of ``atm_dnf.run.summary``) within the scenario's duration.
JSBSim scenarios are covered by the 6-DOF tests.
"""

from __future__ import annotations

import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import summarise_pairs, summary_frame
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario

KINEMATIC = (
    "crossing_90deg",
    "headon_2agents",
    "relations_3agents",
    "ring_6agents",
    "seed_4agents",
    "vertical_3agents",
)
"""The shipped kinematic scenarios (named here, loaded inside the tests, so that one bad
file fails its own test and not the collection of this module)."""

FLOWN_ELSEWHERE = {"seed_4agents"}  # tests/test_section_v.py


def test_the_list_names_every_shipped_kinematic_scenario() -> None:
    models = {p.stem: load_scenario(p).simulation.model for p in scenarios_dir().glob("*.toml")}
    assert sorted(k for k, model in models.items() if model == "kinematic") == list(KINEMATIC)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(KINEMATIC) - FLOWN_ELSEWHERE))
def test_shipped_scenario_is_safe_and_converges(name: str) -> None:
    scenario = load_scenario(scenarios_dir() / f"{name}.toml")
    result = Simulation(scenario).run()
    assert result.status == "ok", result.reason
    summary = summary_frame(result)
    pairs = summarise_pairs(scenario, result.t_s, result.position_m, result.active)
    assert not pairs["violated"].any(), pairs[pairs["violated"]].to_string()
    assert not summary["left_workspace"].any()
    assert summary["arrived"].all(), summary[
        ["agent", "final_position_error_m", "final_azimuth_error_rad"]
    ].to_string()
