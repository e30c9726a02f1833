"""``atm-dnf validate`` makes every check that any command makes, on every kind of file.

Each must-show case is one bad input that used to pass ``validate`` and fail later (at
construction, or allocating memory): it must now give exit 2 and exactly one problem
line naming the key. Every shipped scenario, study and aircraft profile validates.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from atm_dnf.cli.main import main
from atm_dnf.cli.validate import KINDS
from atm_dnf.scenario.model import MAVLINK_MAX_FLEET

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
STUDIES = sorted((REPO / "scenarios" / "studies").glob("*.toml"))
SEARCH_SPECS = sorted((REPO / "scenarios" / "search").glob("*.toml"))
PROFILES = sorted((REPO / "aircraft").glob("*.toml"))

HEAD = """\
schema_version = 1
name = "t"

[world]
radius_m = 1.0

[simulation]
duration_s = {duration_s}
physics_hz = 100
planner_hz = 100
log_hz = 50

[surveillance]
kind = "{kind}"
{surveillance}
"""


def agents_text(n: int) -> str:
    """``n`` small agents on parallel tracks (no overlaps, centres inside the workspace)."""
    rows = []
    for i in range(n):
        x = -0.8 + 1.6 * i / max(1, n - 1)
        rows.append(
            f'[[agents]]\nid = "A{i}"\nradius_m = 0.002\nposition_m = [{x!r}, -0.5, 0.0]\n'
            f"attitude_deg = [0.0, 0.0, 90.0]\ngoal_m = [{x!r}, 0.5, 0.0]\n"
            "goal_attitude_deg = [0.0, 90.0]\n"
        )
    return "\n".join(rows)


def scenario_text(
    n: int = 2, *, kind: str = "mavlink", duration_s: float = 2.0, surveillance: str = ""
) -> str:
    head = HEAD.format(duration_s=repr(duration_s), kind=kind, surveillance=surveillance)
    return head + "\n" + agents_text(n)


def validate(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    code = main(["validate", str(path)])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_problem(code: int, out: str, err: str, key: str) -> str:
    """Exit 2, nothing on stdout, exactly one stderr line, naming ``key``."""
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert f": {key}: expected " in lines[0], lines[0]
    return lines[0]


def test_the_base_case_is_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = validate(tmp_path, scenario_text(), capsys)
    assert (code, err) == (0, "")
    assert out.endswith(": ok (2 agents)\n")


def test_a_ghost_id_inside_the_fleet_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ghost = '\n[[surveillance.intruders]]\nkind = "ghost"\nsystem_id = 2\n'
    code, out, err = validate(tmp_path, scenario_text(3, surveillance=ghost), capsys)
    line = one_problem(code, out, err, "surveillance.intruders[0].system_id")
    assert "outside the fleet's 1..3" in line
    # just outside the fleet is fine
    ghost4 = ghost.replace("system_id = 2", "system_id = 4")
    assert validate(tmp_path, scenario_text(3, surveillance=ghost4), capsys)[0] == 0


def test_more_aircraft_than_mavlink_carries_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    n = MAVLINK_MAX_FLEET + 1
    assert n == 200
    code, out, err = validate(tmp_path, scenario_text(n), capsys)
    line = one_problem(code, out, err, "agents")
    assert "at most 199 aircraft" in line and "200 aircraft" in line
    # the limit itself is fine, and ideal surveillance has none
    assert validate(tmp_path, scenario_text(MAVLINK_MAX_FLEET), capsys)[0] == 0
    assert validate(tmp_path, scenario_text(n, kind="ideal"), capsys)[0] == 0


def test_the_limit_is_the_one_mavlink_surveillance_applies() -> None:
    from atm_dnf.surveillance.mavlink_surveillance import MAX_FLEET

    assert MAX_FLEET == MAVLINK_MAX_FLEET


def test_a_run_too_long_for_the_memory_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = validate(tmp_path, scenario_text(2, duration_s=1e9), capsys)
    line = one_problem(code, out, err, "simulation.duration_s")
    assert "GiB" in line and "got 1000000000.0" in line


def test_a_run_too_long_gives_exit_2_without_traceback(tmp_path: Path) -> None:
    path = tmp_path / "long.toml"
    path.write_text(scenario_text(2, kind="ideal", duration_s=1e9), encoding="utf-8")
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "r")]):
        proc = subprocess.run(
            [sys.executable, "-m", "atm_dnf", *command],
            capture_output=True,
            text=True,
            cwd=REPO,
            timeout=120,
            check=False,
        )
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        assert len(proc.stderr.splitlines()) == 1
        assert f"{path}: simulation.duration_s: expected a run whose log fits" in proc.stderr
    assert not (tmp_path / "r").exists()


BAD_STUDY = """\
schema_version = 1
name = "bad"

[[generators]]
kind = "head_on"
count = 0
"""


def test_a_bad_study_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = validate(tmp_path, BAD_STUDY, capsys)
    line = one_problem(code, out, err, "generators[0].count")
    assert line.endswith("expected an integer >= 1, got 0")


def test_a_study_is_recognised_by_its_content(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = validate(tmp_path, BAD_STUDY.replace("count = 0", "count = 2"), capsys)
    assert (code, err) == (0, "")
    assert out.endswith(": ok (study, 2 runs)\n")


def test_a_file_of_two_kinds_is_one_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = scenario_text() + '\n[[generators]]\nkind = "head_on"\n'
    code, out, err = validate(tmp_path, text, capsys)
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"{tmp_path / 'case.toml'}: (file): expected the top-level keys of one kind of file, "
        "got scenario (agents), study (generators)"
    ]


def test_every_kind_has_its_own_markers() -> None:
    markers = [m for kind in KINDS for m in kind.markers]
    assert len(markers) == len(set(markers))
    assert {kind.name for kind in KINDS} == {"scenario", "study", "aircraft profile", "search spec"}


@pytest.mark.parametrize(
    "path", SCENARIOS + STUDIES + PROFILES + SEARCH_SPECS, ids=lambda p: p.stem
)
def test_every_shipped_file_validates_without_warnings(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    assert out.out.startswith(f"{path}: ok (")


def test_the_shipped_files_are_all_found() -> None:
    assert (len(SCENARIOS), len(STUDIES), len(PROFILES), len(SEARCH_SPECS)) == (12, 7, 3, 1)


def test_a_setting_the_kind_ignores_is_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = scenario_text(kind="ideal", surveillance="latency_s = 0.2\nsigning = true")
    code, out, err = validate(tmp_path, text, capsys)
    assert code == 0
    assert out.endswith(": ok (2 agents)\n")
    path = tmp_path / "case.toml"
    assert sorted(err.splitlines()) == [
        f"{path}: surveillance.latency_s: warning: ignored: read only with surveillance.kind = "
        '"mavlink"; got 0.2',
        f"{path}: surveillance.signing: warning: ignored: read only with surveillance.kind = "
        '"mavlink"; got true (a boolean)',
    ]


def test_a_default_value_is_never_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = scenario_text(kind="ideal", surveillance="latency_s = 0.0\nrate_hz = 2.0")
    assert validate(tmp_path, text, capsys) == (0, f"{tmp_path / 'case.toml'}: ok (2 agents)\n", "")


def test_a_field_of_the_other_intruder_kind_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ghost = '\n[[surveillance.intruders]]\nkind = "ghost"\ntarget = "A0"\n'
    code, out, err = validate(tmp_path, scenario_text(surveillance=ghost), capsys)
    line = one_problem(code, out, err, "surveillance.intruders[0].target")
    assert 'only kind = "false_position" uses it' in line


def test_intruders_over_udp_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = scenario_text(
        surveillance='transport = "udp"\n\n[[surveillance.intruders]]\nkind = "ghost"\n'
    )
    code, out, err = validate(tmp_path, text, capsys)
    one_problem(code, out, err, "surveillance.intruders")
