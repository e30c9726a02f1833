"""``simulation.autopilot_backend``: a scenario chooses where the 6-DOF autopilot runs.

The setting reaches the model (the run flies the backend it names, bit for bit the
same run as the model built with that backend directly), is validated like every key
(one line, exit 2), is a warning where it is not read (the kinematic model), and
``"jsbsim"`` is refused for a profile that asks for position feedback, which only the
Python backend implements.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

import atm_dnf.scenario.consistency as consistency
from atm_dnf.cli.main import main
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.run.factory import make_envelope, make_flight_model
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.writer import scenario_to_toml

REPO = Path(__file__).resolve().parents[1]
HEADON = REPO / "scenarios" / "headon_c172p.toml"
SHORT_S = 3.0  # [s] of flight: enough for both backends to engage and fly commands


def _scenario_file(tmp_path: Path, simulation_lines: str, name: str = "case.toml") -> Path:
    text = HEADON.read_text(encoding="utf-8").replace(
        "[simulation]\n", "[simulation]\n" + simulation_lines, 1
    )
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _validate(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(["validate", str(path)])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("backend", ["jsbsim", "python"])
def test_the_scenario_names_the_backend_the_run_flies(tmp_path: Path, backend: str) -> None:
    scenario = load_scenario(_scenario_file(tmp_path, f'autopilot_backend = "{backend}"\n'))
    scenario = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, duration_s=SHORT_S)
    )
    assert scenario.simulation.autopilot_backend == backend
    model = make_flight_model(scenario)
    assert isinstance(model, JSBSimModel) and model.autopilot_backend == backend
    model.close()
    by_setting = Simulation(scenario).run()
    direct = JSBSimModel.from_scenario(scenario, make_envelope(scenario), autopilot_backend=backend)
    by_argument = Simulation(scenario, flight_model=direct).run()
    assert by_setting.status == by_argument.status == "ok"
    np.testing.assert_array_equal(by_setting.position_m, by_argument.position_m)  # bit for bit
    np.testing.assert_array_equal(by_setting.orientation_rad, by_argument.orientation_rad)


def test_the_two_backends_fly_the_same_encounter_closely_but_not_identically(
    tmp_path: Path,
) -> None:
    """Same laws, different timing (the system reads part of its state one frame later)."""
    runs = {}
    for backend in ("jsbsim", "python"):
        scenario = load_scenario(
            _scenario_file(tmp_path, f'autopilot_backend = "{backend}"\n', f"{backend}.toml")
        )
        scenario = dataclasses.replace(
            scenario, simulation=dataclasses.replace(scenario.simulation, duration_s=20.0)
        )
        runs[backend] = Simulation(scenario).run()
    gap = np.abs(runs["jsbsim"].position_m - runs["python"].position_m).max()
    assert 0.0 < gap < 0.1  # [m] after 20 s at 50 m/s (seen: 0.007 m)


def test_without_the_setting_the_default_is_unchanged(tmp_path: Path) -> None:
    scenario = load_scenario(HEADON)
    assert scenario.simulation.autopilot_backend is None
    model = make_flight_model(scenario)
    assert isinstance(model, JSBSimModel) and model.autopilot_backend == "jsbsim"
    model.close()
    assert "autopilot_backend" not in scenario_to_toml(scenario)  # run ids unchanged


def test_the_setting_round_trips_through_the_writer(tmp_path: Path) -> None:
    scenario = load_scenario(_scenario_file(tmp_path, 'autopilot_backend = "python"\n'))
    written = tmp_path / "written.toml"
    written.write_text(scenario_to_toml(scenario), encoding="utf-8")
    assert load_scenario(written) == dataclasses.replace(scenario, source=written)


def test_an_unknown_backend_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario_file(tmp_path, 'autopilot_backend = "fortran"\n')
    code, out, err = _validate(path, capsys)
    assert (code, out) == (2, "")
    assert len(err.splitlines()) == 1, err
    assert "simulation.autopilot_backend: expected " in err and '"python"' in err
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def test_the_kinematic_model_ignores_it_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _scenario_file(tmp_path, 'autopilot_backend = "python"\n')
    path.write_text(path.read_text().replace('model = "jsbsim"', 'model = "kinematic"'))
    code, out, err = _validate(path, capsys)
    assert code == 0 and out.endswith(": ok (2 agents)\n")
    assert err.splitlines() == [
        f"{path}: simulation.autopilot_backend: warning: ignored: read only with "
        'simulation.model = "jsbsim"; got "python"'
    ]


def test_the_system_backend_is_refused_for_position_feedback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A profile with ``position_feedback = true`` (a copy of c172p in a profile folder of
    the test's own) can be flown by the Python backend only."""
    folder = tmp_path / "aircraft"
    shutil.copytree(REPO / "aircraft", folder)
    profile = folder / "c172p.toml"
    text = profile.read_text(encoding="utf-8")
    assert text.count("position_feedback = false") == 1
    profile.write_text(text.replace("position_feedback = false", "position_feedback = true"))
    monkeypatch.setattr(consistency, "aircraft_dir", lambda: folder)
    refused = _scenario_file(tmp_path, 'autopilot_backend = "jsbsim"\n', "system.toml")
    code, out, err = _validate(refused, capsys)
    assert (code, out) == (2, "")
    assert err.splitlines() == [
        f'{refused}: simulation.autopilot_backend: expected "python" (agents[0] flies '
        '"c172p", whose profile asks for position feedback, which the JSBSim-system '
        'autopilot does not implement), got "jsbsim"'
    ]
    for lines in ('autopilot_backend = "python"\n', ""):
        accepted = _scenario_file(tmp_path, lines, "accepted.toml")
        assert _validate(accepted, capsys)[0] == 0


def test_a_study_sweeps_the_backend_like_any_key(tmp_path: Path) -> None:
    from atm_dnf.batch import load_study

    study = tmp_path / "backends.toml"
    study.write_text(
        'schema_version = 1\nname = "backends"\n'
        f'[[scenarios]]\nfile = "{HEADON.as_posix()}"\n\n'
        '[grid]\n"simulation.autopilot_backend" = ["jsbsim", "python"]\n',
        encoding="utf-8",
    )
    runs = load_study(study).runs
    backends = sorted(r.scenario.simulation.autopilot_backend for r in runs)
    assert backends == ["jsbsim", "python"]
    assert len({r.run_id for r in runs}) == 2  # two distinct runs
