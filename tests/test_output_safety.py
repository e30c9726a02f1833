"""Output folders: nothing atm-dnf did not make is deleted or overwritten; one line per failure.

Every command is run through the real CLI (``atm_dnf.cli.main.main`` in-process, or
``python -m atm_dnf`` in a subprocess where exit codes, signals and stderr lines matter).
"""

from __future__ import annotations

import errno
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from atm_dnf import __version__
from atm_dnf.batch.engine import clean_stale
from atm_dnf.cli.main import main
from atm_dnf.outputs import MARKER, Owner, read_marker, write_marker
from atm_dnf.run import folder as folder_module

REPO = Path(__file__).resolve().parents[1]
POLL_S = 0.02  # [s] polling period of a wait for a condition
START_TIMEOUT_S = 120.0  # [s] generous: the machine is shared
CTRL_C_RUN_S = 20.0  # [s] simulated per run of the interrupted batch (about 1 s of wall time)
CTRL_C_SEEDS = 32  # the batch is still flying ensembles after its first publication
CTRL_C_RUNS = 3 * CTRL_C_SEEDS  # 3 resolvers x 32 seeds
SCHEDULER_LIMIT_S = 30.0  # [s] the refusal must come well before this (stated timeout 10 s)

SHORT = """
schema_version = 1
name = "short_headon"
[world]
radius_m = 1.0
[simulation]
duration_s = {duration}
physics_hz = 200
planner_hz = 200
log_hz = 20
[[agents]]
id = "A"
radius_m = 0.05
position_m = [-0.5, 0.0, 0.0]
goal_m = [0.5, 0.0, 0.0]
[[agents]]
id = "B"
radius_m = 0.05
position_m = [0.5, 0.02, 0.0]
attitude_deg = [0.0, 0.0, 180.0]
goal_m = [-0.5, 0.02, 0.0]
goal_attitude_deg = [0.0, 180.0]
"""

CROSSING_C172P = """
schema_version = 1
name = "crossing_c172p_tiny"
[world]
radius_m = 6000.0
origin_alt_m = 1500.0
[simulation]
model = "jsbsim"
speed_policy = "flyable"
duration_s = 3.0
physics_hz = 120
planner_hz = 10
autopilot_hz = 30
log_hz = 10
[planner]
k = 4.0
[[agents]]
id = "A"
radius_m = 150.0
position_m = [-2500.0, 0.0, 0.0]
goal_m = [2500.0, 0.0, 0.0]
aircraft = "c172p"
[[agents]]
id = "B"
radius_m = 150.0
position_m = [0.0, -2500.0, 20.0]
attitude_deg = [0.0, 0.0, 90.0]
goal_m = [0.0, 2500.0, 20.0]
goal_attitude_deg = [0.0, 90.0]
aircraft = "c172p"
"""

STUDY = """
schema_version = 1
name = "{name}"
[[scenarios]]
file = "short.toml"
[grid]
"planner.resolver" = {resolvers}
"""


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under ``folder`` (relative) -> its bytes (None for a folder)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


def foreign_folder(tmp_path: Path) -> Path:
    """A folder atm-dnf did not make: a file and a subfolder holding a file."""
    folder = tmp_path / "mine"
    (folder / "data").mkdir(parents=True)
    (folder / "notes.txt").write_text("my notes\n")
    (folder / "data" / "important.csv").write_bytes(b"a,b\n1,2\n")
    return folder


@pytest.fixture()
def short(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT.format(duration=0.5))
    return path


def _study(tmp_path: Path, name: str, resolvers: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(STUDY.format(name=name, resolvers=resolvers))
    return path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "atm_dnf", *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )


def _commands(tmp_path: Path, short: Path) -> dict[str, list[str]]:
    """Each writing command, given ``--out`` last (the folder is appended)."""
    crossing = tmp_path / "crossing.toml"
    crossing.write_text(CROSSING_C172P)
    study = _study(tmp_path, "tiny", '["dnf", "none"]')
    return {
        "run": ["run", str(short), "--no-plots"],
        "compare": ["compare", str(crossing), "--no-plots"],
        "generate": ["generate", "head_on", "--count", "2"],
        "batch": ["batch", str(study), "--jobs", "1", "--no-plots"],
    }


EXPECTED = {  # what each command's folder holds (top level), marker included
    "run": {MARKER, "manifest.json", "scenario.toml", "states.csv", "summary.csv", "pairs.csv",
            "separation.csv", "events.csv", "monitors.csv"},
    "compare": {MARKER, "kinematic", "jsbsim", "tracking.csv"},
    "generate": {MARKER, "encounters.csv", "head_on_s0_0000.toml", "head_on_s0_0001.toml"},
    "batch": {MARKER, "batch_plan.json", "batch_summary.csv", "batch_groups.csv",
              "batch_compare.csv", "runs"},
}  # fmt: skip


@pytest.mark.parametrize("command", ["run", "compare", "generate", "batch"])
def test_a_foreign_folder_is_refused_unchanged_and_replaced_only_with_overwrite(
    command: str, tmp_path: Path, short: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = foreign_folder(tmp_path)
    before = snapshot(folder)
    args = _commands(tmp_path, short)[command]
    assert main([*args, "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "atm-dnf did not make it" in err and "--overwrite" in err
    assert snapshot(folder) == before  # every byte
    assert main([*args, "--out", str(folder), "--overwrite"]) == 0
    assert {p.name for p in folder.iterdir()} == EXPECTED[command]  # the new output only
    assert read_marker(folder)["command"] == command  # type: ignore[index]
    assert not list(tmp_path.glob(".mine.atm-dnf-*"))  # no staging or old folder left


@pytest.mark.parametrize("command", ["run", "compare", "generate", "batch"])
def test_out_naming_a_file_is_one_line_and_exit_2(
    command: str, tmp_path: Path, short: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "a_file.txt"
    target.write_text("keep me\n")
    assert main([*_commands(tmp_path, short)[command], "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err == f"{target}: --out: expected a folder, got an existing file\n"
    assert target.read_text() == "keep me\n"


def test_a_run_into_its_own_earlier_folder_replaces_it_whole(tmp_path: Path, short: Path) -> None:
    """A MAVLink run's traffic.tlog and figures do not survive into a later ideal run."""
    out = tmp_path / "run"
    assert main(["run", str(short), "--out", str(out)]) == 0
    assert (out / "plots" / "trajectories.png").is_file()
    (out / "traffic.tlog").write_bytes(b"old")  # as an earlier MAVLink run left it
    assert main(["run", str(short), "--out", str(out), "--no-plots"]) == 0
    assert {p.name for p in out.iterdir()} == EXPECTED["run"]


def test_another_commands_folder_is_refused(tmp_path: Path, short: Path, capsys) -> None:
    out = tmp_path / "gen"
    assert main(["generate", "head_on", "--out", str(out)]) == 0
    before = snapshot(out)
    assert main(["run", str(short), "--out", str(out)]) == 2
    assert "holds the output of `atm-dnf generate`" in capsys.readouterr().err
    assert snapshot(out) == before


def test_a_batch_folder_resumes_only_its_own_study(
    tmp_path: Path, short: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    study_a = _study(tmp_path, "study_a", '["dnf", "none"]')
    study_b = _study(tmp_path, "study_b", '["dnf", "mvp"]')
    out = tmp_path / "batch"
    assert main(["batch", str(study_a), "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    capsys.readouterr()
    before = snapshot(out)
    assert main(["batch", str(study_b), "--out", str(out), "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds another study" in err
    assert snapshot(out) == before
    assert main(["batch", str(study_a), "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert f"study study_a: all 2 runs already in {out}" in err  # resumed, nothing announced
    assert len(pd.read_csv(out / "batch_summary.csv")) == 2


def test_clean_stale_removes_only_the_staging_folders_atm_dnf_made(tmp_path: Path) -> None:
    """Issue 10, item 1: ``runs/seed`` and ``runs/mydata/important.txt`` survive a batch."""
    (tmp_path / "runs" / "seed").mkdir(parents=True)
    (tmp_path / "runs" / "seed" / "states.csv").write_text("t_s\n0\n")
    (tmp_path / "runs" / "mydata").mkdir()
    (tmp_path / "runs" / "mydata" / "important.txt").write_text("keep\n")
    (tmp_path / ".tmp-notes").mkdir()
    (tmp_path / ".tmp-notes" / "draft.txt").write_text("mine\n")
    ours = tmp_path / ".tmp-0123456789abcdef-deadbeef"
    ours.mkdir()
    write_marker(ours, Owner("batch-run"))
    (ours / "states.csv").write_text("partial")
    (tmp_path / ".tmp-killed-before-marker").mkdir()  # empty: killed between mkdir and marker
    # killed while the marker was written: the file exists, empty or cut short
    for name, text in (("empty", ""), ("cut", '{"made_by": "atm-d')):
        (tmp_path / f".tmp-killed-marking-{name}").mkdir()
        (tmp_path / f".tmp-killed-marking-{name}" / MARKER).write_text(text)
    # a cut-short marker beside anything else is not recognised as ours: kept
    (tmp_path / ".tmp-unknown").mkdir()
    (tmp_path / ".tmp-unknown" / MARKER).write_text("")
    (tmp_path / ".tmp-unknown" / "notes.txt").write_text("mine\n")
    before = snapshot(tmp_path)
    assert clean_stale(tmp_path) == 4
    after = snapshot(tmp_path)
    kept = {k: v for k, v in before.items() if not k.startswith((ours.name, ".tmp-killed"))}
    assert after == kept


def test_an_unreachable_scheduler_is_one_line_exit_2_and_nothing_written(
    tmp_path: Path, short: Path
) -> None:
    with socket.socket() as sock:  # a real port on loopback where nothing listens
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    study = _study(tmp_path, "tiny", '["dnf"]')
    out = tmp_path / "batch"
    before = snapshot(tmp_path)
    started = time.monotonic()
    done = _cli("batch", str(study), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}",
                cwd=tmp_path)  # fmt: skip
    elapsed = time.monotonic() - started
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert f"--scheduler tcp://127.0.0.1:{port}: expected a Dask scheduler" in done.stderr
    assert elapsed < SCHEDULER_LIMIT_S
    assert snapshot(tmp_path) == before  # nothing written, not even the batch folder


def test_disk_full_while_writing_publishes_nothing(
    tmp_path: Path, short: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """A full disk cannot be made safely: the CSV write raises ENOSPC as the OS would."""
    out = tmp_path / "run"
    assert main(["run", str(short), "--out", str(out), "--no-plots"]) == 0
    before = snapshot(out)
    real = folder_module.write_csv  # the run folder's one CSV writer

    def full_disk(frame: pd.DataFrame, path: Path) -> None:
        if str(path).endswith("summary.csv"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(frame, path)

    monkeypatch.setattr(folder_module, "write_csv", full_disk)
    assert main(["run", str(short), "--out", str(out), "--no-plots"]) == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "No space left on device: summary.csv" in err and "nothing was published" in err
    assert snapshot(out) == before  # the earlier run folder, byte for byte
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "short.toml"]  # no staging


def test_an_out_below_a_file_is_one_line(tmp_path: Path, short: Path, capsys) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    assert main(["run", str(short), "--out", str(blocker / "run")]) == 2
    assert capsys.readouterr().err == (
        f"{blocker / 'run'}: --out: expected a folder path, but {blocker} is a file\n"
    )


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_an_unwritable_folder_is_one_line(tmp_path: Path, short: Path, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["run", str(short), "--out", str(locked / "run")]) == 2
        assert capsys.readouterr().err == (
            f"{locked / 'run'}: --out: cannot write there ({locked} is not writable)\n"
        )
    finally:
        locked.chmod(0o700)


def test_ctrl_c_of_a_batch_is_one_line_exit_130_and_resumes(tmp_path: Path) -> None:
    (tmp_path / "short.toml").write_text(SHORT.format(duration=CTRL_C_RUN_S))
    study = _study(tmp_path, "slow", '["dnf", "none", "mvp"]')
    study.write_text(study.read_text() + f'"simulation.seed" = {list(range(CTRL_C_SEEDS))}\n')
    out = tmp_path / "batch"
    proc = subprocess.Popen(
        [sys.executable, "-m", "atm_dnf", "batch", str(study), "--out", str(out), "--jobs", "2"],
        cwd=tmp_path, env=_env(), start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip

    def published() -> int:
        return len(list((out / "runs").glob("*/batch_run.json")))

    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while published() == 0:
            assert proc.poll() is None and time.monotonic() < deadline, "no run was published"
            time.sleep(POLL_S)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    lines = [line for line in err.splitlines() if not line.startswith("study slow:")]
    assert lines == [f"atm-dnf: interrupted; {out} keeps the finished runs; the same command "
                     "resumes it"]  # fmt: skip
    done_before = published()
    assert 1 <= done_before < CTRL_C_RUNS
    again = _cli("batch", str(study), "--out", str(out), "--jobs", "2", "--no-plots", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"({done_before} already in {out})" in again.stderr
    assert len(pd.read_csv(out / "batch_summary.csv")) == CTRL_C_RUNS
    assert not list(out.glob(".tmp-*"))


def test_version_prints_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"atm-dnf {__version__}\n"


def test_progress_only_with_progress_and_never_with_quiet(tmp_path: Path, short: Path) -> None:
    """stderr of a subprocess is not a terminal: silent unless --progress."""
    plain = _cli("run", str(short), "--out", str(tmp_path / "a"), "--no-plots", cwd=tmp_path)
    shown = _cli("run", str(short), "--out", str(tmp_path / "b"), "--no-plots", "--progress",
                 cwd=tmp_path)  # fmt: skip
    assert plain.returncode == shown.returncode == 0
    assert plain.stderr == ""
    assert "short_headon: 100%" in shown.stderr and "0.5/0.5 s simulated" in shown.stderr
    both = _cli("run", str(short), "--out", str(tmp_path / "c"), "--progress", "--quiet",
                cwd=tmp_path)  # fmt: skip
    assert both.returncode == 2  # one or the other
