"""Resuming a killed search gives the same history; worst cases rerun exactly; folders are guarded.

A search run in its own process group is killed (SIGKILL, workers included)
once its history holds :data:`KILL_AFTER` rows (a condition, not a sleep),
then run again in the same folder: its history must equal, byte for byte,
that of an uninterrupted search of the same spec, and so must the history of
the same search evaluated on a real Dask cluster. ``atm-dnf run
worst_none.toml`` must give exactly the objective the summary reports.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from atm_dnf.cli.main import main
from atm_dnf.search.objective import objective_value
from tests.search_specs import HEAD_ON, write_spec
from tests.test_batch_run import dask_cluster  # noqa: F401  (a real scheduler, two workers)

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("search_resume")]

BUDGET, POPULATION = 30, 5
KILL_AFTER = 10
"""History rows (two generations) after which the first search is killed."""
DEADLINE_S = 300.0


def _rows(path: Path) -> int:
    try:
        with path.open(encoding="utf-8", newline="") as handle:
            return sum(1 for _ in csv.DictReader(handle))
    except OSError:
        return 0


@pytest.fixture(scope="module")
def searched(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(spec, folder of an uninterrupted search)."""
    root = tmp_path_factory.mktemp("search_resume")
    spec = write_spec(root, HEAD_ON, budget=BUDGET, population=POPULATION, seed=7)
    out = root / "whole"
    assert main(["search", str(spec), "--out", str(out), "--jobs", "2"]) == 0
    return spec, out


def test_a_killed_and_resumed_search_has_the_same_history(
    searched: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec, whole = searched
    out = tmp_path / "killed"
    history = out / "search_history.csv"
    command = [sys.executable, "-m", "atm_dnf", "search", str(spec), "--out", str(out)]
    proc = subprocess.Popen(
        [*command, "--jobs", "2", "--no-plots"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        start = time.monotonic()
        while _rows(history) < KILL_AFTER:
            assert proc.poll() is None, "the search ended before it could be killed"
            assert time.monotonic() - start < DEADLINE_S
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    done_before = _rows(history)
    assert KILL_AFTER <= done_before < BUDGET
    assert main(["search", str(spec), "--out", str(out), "--jobs", "2", "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert f"({POPULATION} run, 0 replayed)" in err  # the rest was run
    assert f"(0 run, {POPULATION} replayed)" in err  # the recorded batches were not
    assert history.read_bytes() == (whole / "search_history.csv").read_bytes()
    assert _rows(history) == BUDGET


def test_the_worst_case_file_reruns_to_the_reported_objective(
    searched: tuple[Path, Path], tmp_path: Path
) -> None:
    _, whole = searched
    summary = json.loads((whole / "search_summary.json").read_text(encoding="utf-8"))
    worst = summary["resolvers"]["none"]["worst"]
    assert worst["reproduced"] is True
    folder = tmp_path / "again"
    code = main(["run", str(whole / "worst_none.toml"), "--out", str(folder), "--no-plots"])
    assert code == 0
    assert objective_value("min_separation", [folder]) == worst["objective"]  # exactly
    assert (whole / "search_convergence.png").stat().st_size > 1000
    assert (whole / "worst_none" / "plots").is_dir()


def test_a_foreign_or_other_search_folder_is_refused(
    searched: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec, whole = searched
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["search", str(spec), "--out", str(foreign)]) == 2
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    assert (foreign / "notes.txt").read_text(encoding="utf-8") == "mine"
    before = (whole / "search_history.csv").read_bytes()
    assert main(["search", str(spec), "--out", str(whole), "--seed", "8"]) == 2
    assert (whole / "search_history.csv").read_bytes() == before
    lines = capsys.readouterr().err.strip().splitlines()
    problems = [line for line in lines if ": --out: " in line]
    assert len(problems) == 2
    assert "atm-dnf did not make it" in problems[0]
    assert "another study" in problems[1]  # another search spec: another content hash


def test_a_dask_cluster_gives_the_same_history(
    searched: tuple[Path, Path],
    dask_cluster: str,  # noqa: F811
    tmp_path: Path,
) -> None:
    spec, whole = searched
    out = tmp_path / "dask"
    command = ["search", str(spec), "--out", str(out), "--scheduler", dask_cluster]
    assert main([*command, "--no-plots"]) == 0
    assert (out / "search_history.csv").read_bytes() == (whole / "search_history.csv").read_bytes()
