"""Batch runs end to end: kill and resume, a real Dask cluster, conflicts, failures.

The study is ``scenarios/studies/ci_conflicts.toml`` (24 kinematic runs). One
local batch is killed with SIGKILL part-way and run again; its folder is then
the reference for the Dask run and for the conflict counts.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pandas as pd
import pytest

from atm_dnf.batch import Study, load_study, run_batch
from atm_dnf.batch.job import RECORD
from atm_dnf.paths import scenarios_dir

# one xdist worker for the whole module (with --dist loadgroup): the local batch is shared
pytestmark = pytest.mark.xdist_group("batch_runs")

REPO = Path(__file__).resolve().parents[1]
STUDY = scenarios_dir() / "studies" / "ci_conflicts.toml"
WALL_COLUMNS = ["wall_time_s"]  # the only columns allowed to differ between two batches
START_TIMEOUT_S = 120.0  # [s] generous: the machine may be shared
KILL_AFTER = 3  # published runs before the SIGKILL (of 24)
POLL_S = 0.02  # [s] polling period of a wait for a condition


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _batch_cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "atm_dnf", "batch", str(STUDY), "--out", str(out), *extra]


def _published(out: Path) -> list[Path]:
    runs = out / "runs"
    return [p for p in runs.iterdir() if (p / RECORD).is_file()] if runs.is_dir() else []


def _stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> None:
    """Signal the process group we started (its own session), then reap it."""
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


def _wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s`` [s]."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(POLL_S)


@pytest.fixture(scope="module")
def local_batch(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """Run the study, SIGKILL it once KILL_AFTER runs are published, run it again to completion.

    What was published is counted after the kill, from the folder itself, so the
    count the rerun must skip is exact however many runs finished meanwhile.
    """
    out = tmp_path_factory.mktemp("local") / "batch"
    first = subprocess.Popen(
        _batch_cmd(out, "--jobs", "2"),
        cwd=REPO,
        env=_env(),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for(
            lambda: len(_published(out)) >= KILL_AFTER or first.poll() is not None,
            START_TIMEOUT_S,
            f"{KILL_AFTER} published runs",
        )
    finally:
        _stop(first, signal.SIGKILL)  # the whole group: the batch and its workers
    done_at_kill = len(_published(out))
    second = subprocess.run(
        _batch_cmd(out, "--jobs", "2"), cwd=REPO, env=_env(), capture_output=True, text=True
    )
    return {
        "out": out,
        "done_at_kill": done_at_kill,
        "first_returncode": first.returncode,
        "second": second,
    }


@pytest.mark.slow
def test_killed_batch_resumes_with_every_run_exactly_once(local_batch: dict) -> None:
    out: Path = local_batch["out"]
    study = load_study(STUDY)
    planned = sorted(r.run_id for r in study.runs)
    second = local_batch["second"]
    assert second.returncode == 0, second.stderr
    # really killed part-way: by the signal, not by finishing, with runs published and runs left
    assert local_batch["first_returncode"] == -signal.SIGKILL
    assert KILL_AFTER <= local_batch["done_at_kill"] < len(planned)
    # the rerun skipped what was published before the kill and ran only the rest
    done = local_batch["done_at_kill"]
    assert f"{len(planned) - done} of {len(planned)} runs to do ({done} already in" in second.stderr
    assert sorted(p.name for p in (out / "runs").iterdir()) == planned
    assert not list(out.glob(".tmp-*"))
    summary = pd.read_csv(out / "batch_summary.csv")
    assert summary["run_id"].tolist() == planned  # one row per run, sorted by id
    assert (summary["status"] == "ok").all()
    groups = pd.read_csv(out / "batch_groups.csv")
    assert {"mean", "std", "ci95_low", "ci95_high", "count"} <= set(groups.columns)
    assert set(groups["planner.resolver"]) == {"dnf", "none", "mvp"}
    assert (out / "plots" / "min_separation.png").is_file()


@pytest.mark.slow
def test_none_loses_separation_where_the_dnf_does_not(local_batch: dict) -> None:
    summary = pd.read_csv(local_batch["out"] / "batch_summary.csv")
    by = summary.groupby("planner.resolver")
    encounters = by["los_dnf_any"].count()
    with_loss = by["los_dnf_any"].sum()
    print("\nruns with a loss of the DNF clearance (ci_conflicts):")
    for resolver in ("none", "dnf", "mvp"):
        print(
            f"  {resolver:4s}: {int(with_loss[resolver])} of {int(encounters[resolver])}, "
            f"min separation / clearance {by['min_separation_norm'].min()[resolver]:.3f}"
        )
    assert int(with_loss["none"]) == int(encounters["none"]) == 8  # every geometry conflicts
    assert int(with_loss["dnf"]) == 0
    assert by["min_separation_norm"].min()["dnf"] > 1.0
    assert set(summary["planner.resolver"]) == {"dnf", "none", "mvp"}  # MVP beside them


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A real ``dask scheduler`` and two ``dask worker`` processes on loopback."""
    dask = str(Path(sys.executable).parent / "dask")
    info = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    common = {"cwd": tmp_path, "env": _env(), "start_new_session": True}
    try:
        procs.append(
            subprocess.Popen(
                [dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                 "--scheduler-file", str(info), "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **common,
            )
        )  # fmt: skip
        _wait_for(info.is_file, START_TIMEOUT_S, "the scheduler file")
        address = json.loads(info.read_text())["address"]
        for k in range(2):
            procs.append(
                subprocess.Popen(
                    [dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                     "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{k}",
                     "--local-directory", str(tmp_path / f"w{k}")],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **common,
                )
            )  # fmt: skip
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
            assert len(client.scheduler_info()["workers"]) == 2
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)


@pytest.mark.slow
def test_dask_cluster_gives_the_same_numbers(
    local_batch: dict, dask_cluster: str, tmp_path: Path
) -> None:
    out = tmp_path / "dask"
    done = subprocess.run(
        _batch_cmd(out, "--scheduler", dask_cluster), cwd=REPO, env=_env(),
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    local = pd.read_csv(local_batch["out"] / "batch_summary.csv").drop(columns=WALL_COLUMNS)
    remote = pd.read_csv(out / "batch_summary.csv").drop(columns=WALL_COLUMNS)
    pd.testing.assert_frame_equal(local, remote, check_exact=True)
    pd.testing.assert_frame_equal(
        pd.read_csv(local_batch["out"] / "batch_groups.csv"),
        pd.read_csv(out / "batch_groups.csv"),
        check_exact=True,
    )


@pytest.mark.slow
def test_a_failed_run_is_recorded_and_the_batch_goes_on(tmp_path: Path) -> None:
    study = load_study(STUDY)
    good = study.runs[0]
    short = dataclasses.replace(
        good.scenario,
        simulation=dataclasses.replace(good.scenario.simulation, duration_s=0.5),
    )
    # a resolver the factory does not know: the run raises inside the worker
    broken = dataclasses.replace(
        short, name="broken", planner=dataclasses.replace(short.planner, resolver="bogus")
    )
    runs = (
        dataclasses.replace(good, run_id="broken0000000000", scenario=broken),
        dataclasses.replace(good, run_id="good000000000000", scenario=short),
    )
    tiny = Study("tiny", "", STUDY, study.grid_keys, runs)
    (tmp_path / ".tmp-stale-run").mkdir()  # left by a killed batch
    records = run_batch(tiny, tmp_path, jobs=1)
    assert [r["status"] for r in records] == ["failed", "ok"]
    assert "unknown resolver 'bogus'" in records[0]["reason"]
    assert (tmp_path / "runs" / "broken0000000000" / "traceback.txt").is_file()
    assert not (tmp_path / ".tmp-stale-run").exists()
    # run again: nothing is redone
    again = run_batch(tiny, tmp_path, jobs=1)
    assert [r["wall_time_s"] for r in again] == [r["wall_time_s"] for r in records]
