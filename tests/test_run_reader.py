"""The run folder's one reader and the public API: light imports, plain results, round trip.

A real kinematic run (headon_2agents, shortened) is flown once through the public API
``atm_dnf.run_scenario``; the tests then read its folder back.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import atm_dnf
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.reader import TABLES, RunFolder, read_run_folder

REPO = Path(__file__).resolve().parents[1]
DURATION_S = 10.0  # [s] a short run: the test is about files, not the encounter
SIMULATOR = ("atm_dnf.run.simulation", "atm_dnf.dynamics", "jsbsim", "pymavlink")
ANALYSIS = ("analysis.plots", "analysis.reports", "analysis.tracking", "analysis.metrics",
            "analysis.batch_plots")  # fmt: skip


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """headon_2agents flown for DURATION_S through the public API, without plots."""
    sc = atm_dnf.load_scenario(scenarios_dir() / "headon_2agents.toml")
    sc = dataclasses.replace(
        sc, simulation=dataclasses.replace(sc.simulation, duration_s=DURATION_S)
    )
    outcome = atm_dnf.run_scenario(sc, tmp_path_factory.mktemp("api") / "headon", plots=False)
    assert outcome.status == "ok", outcome.reason
    return Path(outcome.out_dir)


def _fresh_modules(code: str) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``code``."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, check=True
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _loaded(modules: set[str], roots: tuple[str, ...]) -> list[str]:
    return sorted(m for m in modules if any(m == r or m.startswith(r + ".") for r in roots))


def test_analysis_and_reading_a_run_folder_load_nothing_of_the_simulator(run_dir: Path) -> None:
    code = (
        f"import analysis, {', '.join(ANALYSIS)}\n"
        "import atm_dnf\n"
        f"folder = atm_dnf.read_run_folder({str(run_dir)!r})\n"
        "from analysis.reports import folder_metrics\n"
        f"folder_metrics(__import__('pathlib').Path({str(run_dir)!r}))\n"
        "assert len(folder.states) > 0\n"
    )
    assert _loaded(_fresh_modules(code), SIMULATOR) == []


def test_import_atm_dnf_is_light() -> None:
    """The public names are imported on first use: ``import atm_dnf`` loads no subpackage
    (only the one-line version module)."""
    loaded = _loaded(_fresh_modules("import atm_dnf"), ("atm_dnf",))
    assert loaded == ["atm_dnf", "atm_dnf._version"]


def test_public_api_names_the_functions_of_their_modules() -> None:
    from atm_dnf.run.public import run_scenario
    from atm_dnf.scenario.loader import load_scenario

    assert atm_dnf.load_scenario is load_scenario
    assert atm_dnf.run_scenario is run_scenario
    assert atm_dnf.read_run_folder is read_run_folder
    assert {"load_scenario", "run_scenario", "read_run_folder"} <= set(dir(atm_dnf))
    with pytest.raises(AttributeError, match="no attribute 'run'"):
        atm_dnf.__getattr__("run")


def test_the_reader_gives_back_what_the_writer_wrote(run_dir: Path) -> None:
    folder = read_run_folder(run_dir)
    assert isinstance(folder, RunFolder)
    for table in TABLES:  # the frames equal a plain pandas read of the CSV (agent ids as text)
        raw = pd.read_csv(run_dir / f"{table}.csv", keep_default_na=table != "events")
        frame = getattr(folder, table)
        assert list(frame.columns) == list(raw.columns), table
        assert len(frame) == len(raw), table
    n_samples = len(np.unique(folder.states["t_s"]))
    assert len(folder.states) == 2 * n_samples  # T x N rows, N = 2
    assert folder.manifest["status"] == "ok"
    assert folder.manifest["surveillance_details"] == {"kind": "ideal"}
    assert folder.name == "headon_2agents"
    assert set(folder.goals_m()) == {"A1", "A2"} == set(folder.radii_m())
    radii = folder.radii_m()
    assert folder.clearances_m() == {("A1", "A2"): radii["A1"] + radii["A2"]}
    assert not (run_dir / "traffic.tlog").exists()  # ideal surveillance sends no packets


def test_a_folder_without_states_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"no states\.csv"):
        read_run_folder(tmp_path)


def test_a_mavlink_result_holds_plain_bytes_and_a_description(tmp_path: Path) -> None:
    """RunResult is data: the tlog as bytes (written verbatim) and the description as a dict."""
    from atm_dnf.run.folder import write_run_folder
    from atm_dnf.run.simulation import Simulation

    sc = atm_dnf.load_scenario(scenarios_dir() / "headon_2agents.toml")
    sim = dataclasses.replace(
        sc.simulation, duration_s=2.0, physics_hz=200, planner_hz=100, log_hz=50
    )
    surv = dataclasses.replace(sc.surveillance, kind="mavlink", rate_hz=100.0)
    result = Simulation(dataclasses.replace(sc, simulation=sim, surveillance=surv)).run()
    assert isinstance(result.tlog, bytes) and len(result.tlog) > 0
    assert isinstance(result.surveillance_details, dict)
    assert result.surveillance_details["kind"] == "mavlink"
    folder = write_run_folder(result, tmp_path / "mav")
    assert (folder / "traffic.tlog").read_bytes() == result.tlog
    details = read_run_folder(folder).manifest["surveillance_details"]
    assert details["transport"] == "memory" and details["rate_hz"] == 100.0


def test_a_run_result_is_plain_data() -> None:
    """Every field is an array, a number, text, bytes, a list, a dict, the scenario or None."""
    import pickle

    from atm_dnf.run.simulation import Simulation
    from atm_dnf.scenario.model import Scenario

    sc = atm_dnf.load_scenario(scenarios_dir() / "headon_2agents.toml")
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration_s=1.0))
    result = Simulation(sc).run()
    plain = (np.ndarray, float, int, str, bytes, list, dict, Scenario, type(None))
    for f in dataclasses.fields(result):
        assert isinstance(getattr(result, f.name), plain), f.name
    assert result.tlog is None and result.surveillance_details == {"kind": "ideal"}
    again = pickle.loads(pickle.dumps(result))
    assert np.array_equal(again.position_m, result.position_m)


def test_run_scenario_keeps_a_folder_atm_dnf_did_not_make(tmp_path: Path) -> None:
    """The public API follows ``atm-dnf run``'s folder rules: a non-empty foreign folder is
    refused before anything is written (its file byte-identical), ``overwrite=True`` replaces
    it, and an earlier run folder is replaced without it."""
    from atm_dnf.errors import InputError

    sc = atm_dnf.load_scenario(scenarios_dir() / "headon_2agents.toml")
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration_s=0.5))
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "thesis.txt").write_bytes(b"three years of work")
    with pytest.raises(InputError, match="atm-dnf did not make it"):
        atm_dnf.run_scenario(sc, foreign, plots=False)
    assert sorted(p.name for p in foreign.iterdir()) == ["thesis.txt"]
    assert (foreign / "thesis.txt").read_bytes() == b"three years of work"
    first = atm_dnf.run_scenario(sc, tmp_path / "run", plots=False)
    again = atm_dnf.run_scenario(sc, tmp_path / "run", plots=False)
    assert first.status == again.status == "ok"
    assert (again.out_dir / "states.csv").is_file()
    replaced = atm_dnf.run_scenario(sc, foreign, plots=False, overwrite=True)
    assert replaced.out_dir == foreign and not (foreign / "thesis.txt").exists()
