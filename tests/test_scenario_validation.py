"""Bad scenario files through the real ``atm-dnf validate``: exit 2, one line per problem.

Each case edits a valid two-agent scenario (``BASE``) the way a user might get it wrong and
lists the key paths of the problems it must produce, no more and no fewer. Most cases call
``atm_dnf.cli.main.main`` in-process; a few run ``python -m atm_dnf`` as a subprocess to
prove the exit code and that no traceback reaches the user.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from atm_dnf.cli.main import main

REPO = Path(__file__).resolve().parents[1]

BASE = """\
schema_version = 1
name = "base"
description = "a valid two-agent scenario"

[world]
radius_m = 1.0

[simulation]
model = "kinematic"
speed_policy = "paper"
duration_s = 5.0
physics_hz = 1000
planner_hz = 100
log_hz = 50

[planner]
collision_form = "product"
k = 2.0
eps = 0.05
k_phi = [2.0, 2.0, 2.0]

[surveillance]
kind = "ideal"

[[agents]]
id = "A1"
radius_m = 0.05
position_m = [-0.8, 0.0, 0.0]
attitude_deg = [0.0, 0.0, 0.0]
goal_m = [0.8, 0.0, 0.0]
goal_attitude_deg = [0.0, 0.0]

[[agents]]
id = "A2"
radius_m = 0.05
position_m = [0.0, -0.8, 0.0]
attitude_deg = [0.0, 0.0, 90.0]
goal_m = [0.0, 0.8, 0.0]
goal_attitude_deg = [0.0, 90.0]
"""

AGENTS = BASE[BASE.index("[[agents]]") :]
A2 = 'id = "A2"\nradius_m = 0.05\nposition_m = [0.0, -0.8, 0.0]'
MAVLINK = 'kind = "mavlink"'

# (case id, [(old, new), ...] edits of BASE (first occurrence), expected key paths)
CASES: list[tuple[str, list[tuple[str, str]], list[str]]] = [
    ("not_toml", [("k = 2.0", "k = = 2.0")], ["line 18, column 5"]),
    ("missing_schema_version", [("schema_version = 1\n", "")], ["schema_version"]),
    ("schema_version_2", [("schema_version = 1", "schema_version = 2")], ["schema_version"]),
    ("missing_name", [('name = "base"\n', "")], ["name"]),
    ("empty_name", [('name = "base"', 'name = "  "')], ["name"]),
    ("missing_world_radius", [("radius_m = 1.0\n", "")], ["world.radius_m"]),
    ("world_not_a_table", [("[world]\nradius_m = 1.0\n", ""), ("[simulation]", "world = 1.0\n[simulation]")], ["world"]),  # noqa: E501
    ("no_agents", [(AGENTS, "")], ["agents"]),
    ("empty_agents", [(AGENTS, ""), ("[world]", "agents = []\n[world]")], ["agents"]),
    ("agents_not_tables", [(AGENTS, ""), ("[world]", "agents = [1, 2]\n[world]")], ["agents[0]", "agents[1]"]),  # noqa: E501
    ("missing_agent_id", [('id = "A2"\n', "")], ["agents[1].id"]),
    ("missing_agent_radius", [('id = "A2"\nradius_m = 0.05\n', 'id = "A2"\n')], ["agents[1].radius_m"]),  # noqa: E501
    ("missing_goal", [("goal_m = [0.8, 0.0, 0.0]\n", "")], ["agents[0].goal_m"]),
    ("unknown_top_level_key", [('name = "base"', 'nmae = "base"')], ["nmae", "name"]),
    ("unknown_planner_key", [("k = 2.0", "kk = 2.0")], ["planner.kk"]),
    ("unknown_agent_key", [("position_m = [-0.8", "postion_m = [-0.8")], ["agents[0].postion_m", "agents[0].position_m"]),  # noqa: E501
    ("unknown_table", [(AGENTS, AGENTS + "\n[wrld]\nradius_m = 1.0\n")], ["wrld"]),
    ("unknown_burst_key", [("kind = \"ideal\"", MAVLINK + "\nburst = { p_good_to_bad = 0.1, p_bad = 0.2 }")], ["surveillance.burst.p_bad"]),  # noqa: E501
    ("bool_as_number", [("radius_m = 1.0", "radius_m = true")], ["world.radius_m"]),
    ("string_as_number", [("k = 2.0", 'k = "2.0"')], ["planner.k"]),
    ("number_as_bool", [("log_hz = 50", "log_hz = 50\nstop_when_all_arrived = 1")], ["simulation.stop_when_all_arrived"]),  # noqa: E501
    ("nan", [("eps = 0.05", "eps = nan")], ["planner.eps"]),
    ("inf_duration", [("duration_s = 5.0", "duration_s = inf")], ["simulation.duration_s"]),
    ("inf_in_vector", [("position_m = [-0.8, 0.0, 0.0]", "position_m = [-0.8, -inf, 0.0]")], ["agents[0].position_m"]),  # noqa: E501
    ("goal_vector_length", [("goal_m = [0.8, 0.0, 0.0]", "goal_m = [0.8, 0.0]")], ["agents[0].goal_m"]),  # noqa: E501
    ("k_phi_length", [("k_phi = [2.0, 2.0, 2.0]", "k_phi = [2.0, 2.0]")], ["planner.k_phi"]),
    ("k_phi_negative", [("k_phi = [2.0, 2.0, 2.0]", "k_phi = [2.0, -2.0, 2.0]")], ["planner.k_phi"]),  # noqa: E501
    ("negative_radius", [(A2, A2.replace("0.05", "-0.05"))], ["agents[1].radius_m"]),
    ("zero_world_radius", [("radius_m = 1.0", "radius_m = 0.0")], ["world.radius_m"]),
    ("zero_duration", [("duration_s = 5.0", "duration_s = 0")], ["simulation.duration_s"]),
    ("zero_rate", [("log_hz = 50", "log_hz = 0")], ["simulation.log_hz"]),
    ("float_integer_rate", [("physics_hz = 1000", "physics_hz = 1000.0")], ["simulation.physics_hz"]),  # noqa: E501
    ("negative_seed", [("log_hz = 50", "log_hz = 50\nseed = -1")], ["simulation.seed"]),
    ("enum_model", [('model = "kinematic"', 'model = "kinematik"')], ["simulation.model"]),
    ("enum_speed_policy", [('speed_policy = "paper"', 'speed_policy = "fast"')], ["simulation.speed_policy"]),  # noqa: E501
    ("enum_after_capture", [("log_hz = 50", 'log_hz = 50\nafter_capture = "stop"')], ["simulation.after_capture"]),  # noqa: E501
    ("enum_collision_form", [('collision_form = "product"', 'collision_form = "sum"')], ["planner.collision_form"]),  # noqa: E501
    ("enum_planner_forms", [("k = 2.0", 'k = 2.0\nf_form = "linear"\nworkspace_form = "cube"\nresolver = "orca"')], ["planner.f_form", "planner.workspace_form", "planner.resolver"]),  # noqa: E501
    ("enum_surveillance", [('kind = "ideal"', 'kind = "radar"\nmessage = "HEARTBEAT"\ntransport = "tcp"')], ["surveillance.kind", "surveillance.message", "surveillance.transport"]),  # noqa: E501
    ("enum_intruder_kind", [('kind = "ideal"', MAVLINK), (AGENTS, AGENTS + '\n[[surveillance.intruders]]\nkind = "jammer"\n')], ["surveillance.intruders[0].kind"]),  # noqa: E501
    ("intruder_system_id", [('kind = "ideal"', MAVLINK), (AGENTS, AGENTS + '\n[[surveillance.intruders]]\nkind = "ghost"\nsystem_id = 300\n')], ["surveillance.intruders[0].system_id"]),  # noqa: E501
    ("probabilities", [('kind = "ideal"', MAVLINK + "\ndrop_prob = 1.5\nburst = { p_good_to_bad = 0.1, p_bad_to_good = -0.1 }")], ["surveillance.drop_prob", "surveillance.burst.p_bad_to_good"]),  # noqa: E501
    ("negative_latency", [('kind = "ideal"', MAVLINK + "\nlatency_s = -0.1")], ["surveillance.latency_s"]),  # noqa: E501
    ("planner_rate_not_dividing", [("planner_hz = 100", "planner_hz = 300")], ["simulation.planner_hz"]),  # noqa: E501
    ("surveillance_rate_not_dividing", [('kind = "ideal"', MAVLINK + "\nrate_hz = 3.0")], ["surveillance.rate_hz"]),  # noqa: E501
    ("duplicate_ids", [('id = "A2"', 'id = "A1"')], ["agents[1].id"]),
    ("start_overlap", [("position_m = [0.0, -0.8, 0.0]", "position_m = [-0.75, 0.0, 0.0]")], ["agents[1].position_m"]),  # noqa: E501
    ("goal_overlap", [("goal_m = [0.0, 0.8, 0.0]", "goal_m = [0.8, 0.05, 0.0]")], ["agents[1].goal_m"]),  # noqa: E501
    ("start_on_boundary", [("position_m = [-0.8, 0.0, 0.0]", "position_m = [-1.0, 0.0, 0.0]")], ["agents[0].position_m"]),  # noqa: E501
    ("goal_outside", [("goal_m = [0.0, 0.8, 0.0]", "goal_m = [0.0, 0.8, 0.7]")], ["agents[1].goal_m"]),  # noqa: E501
    ("elevation_90", [("attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [0.0, 90.0, 0.0]")], ["agents[0].attitude_deg"]),  # noqa: E501
    ("deg_and_rad", [("attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [0.0, 0.0, 0.0]\nattitude_rad = [0.0, 0.0, 0.0]")], ["agents[0].attitude_rad"]),  # noqa: E501
    ("jsbsim_needs_flyable_and_aircraft", [('model = "kinematic"', 'model = "jsbsim"'), ("physics_hz = 1000", "physics_hz = 1200")], ["simulation.physics_hz", "simulation.speed_policy", "agents[0].aircraft", "agents[1].aircraft"]),  # noqa: E501
    ("jsbsim_autopilot_rate", [('model = "kinematic"\nspeed_policy = "paper"', 'model = "jsbsim"\nspeed_policy = "flyable"'), (AGENTS, AGENTS.replace('radius_m = 0.05', 'radius_m = 0.05\naircraft = "no_such_plane"'))], ["simulation.physics_hz", "agents[0].aircraft", "agents[1].aircraft"]),  # noqa: E501
    ("flyable_needs_aircraft", [('speed_policy = "paper"', 'speed_policy = "flyable"')], ["agents[0].aircraft", "agents[1].aircraft"]),  # noqa: E501
    ("unknown_aircraft", [('id = "A1"', 'id = "A1"\naircraft = "no_such_plane"')], ["agents[0].aircraft"]),  # noqa: E501
    ("aircraft_path_traversal", [('id = "A1"', 'id = "A1"\naircraft = "../scenarios/seed_4agents"')], ["agents[0].aircraft"]),  # noqa: E501
    ("signing_without_passphrase", [('kind = "ideal"', MAVLINK + "\nsigning = true")], ["surveillance.key_passphrase"]),  # noqa: E501
    ("false_position_targets", [('kind = "ideal"', MAVLINK), (AGENTS, AGENTS + '\n[[surveillance.intruders]]\nkind = "false_position"\ntarget = "ZZ"\n\n[[surveillance.intruders]]\nkind = "false_position"\n')], ["surveillance.intruders[0].target", "surveillance.intruders[1].target"]),  # noqa: E501
    ("sensing_radius_zero", [("eps = 0.05", "eps = 0.05\nsensing_radius_m = 0.0")], ["planner.sensing_radius_m"]),  # noqa: E501
    ("capture_heading_out_of_range", [("eps = 0.05", "eps = 0.05\ncapture_heading_deg = 270.0")], ["planner.capture_heading_deg"]),  # noqa: E501
    ("many_problems_at_once", [("radius_m = 1.0", "raduis_m = 1.0"), ("k = 2.0", "k = -2.0"), ("goal_m = [0.8, 0.0, 0.0]", "goal_m = [0.8, 0.0]"), ('id = "A2"', 'id = "A1"')], ["world.raduis_m", "world.radius_m", "planner.k", "agents[0].goal_m", "agents[1].id"]),  # noqa: E501
]  # fmt: skip


def _edit(edits: list[tuple[str, str]]) -> str:
    text = BASE
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def _problem_lines(stderr: str) -> list[str]:
    """The problem lines of stderr (warnings, ``FILE: key: warning: ...``, left out)."""
    return [line for line in stderr.splitlines() if ": warning: " not in line]


def _keys(stderr: str, path: Path) -> list[str]:
    """Key path of every problem line (between ``FILE: `` and ``: expected``)."""
    keys = []
    for line in _problem_lines(stderr):
        assert line.startswith(f"{path}: "), line
        assert ": expected " in line, line
        keys.append(line[len(f"{path}: ") :].split(": expected ")[0])
    return keys


def test_base_scenario_is_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "base.toml"
    path.write_text(BASE, encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr()
    assert out.out == f"{path}: ok (2 agents)\n"
    assert out.err == ""


def test_there_are_at_least_25_kinds_of_bad_file() -> None:
    assert len({case for case, _, _ in CASES}) == len(CASES) >= 25


@pytest.mark.parametrize(("case", "edits", "keys"), CASES, ids=[c[0] for c in CASES])
def test_bad_scenario(
    case: str,
    edits: list[tuple[str, str]],
    keys: list[str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / f"{case}.toml"
    path.write_text(_edit(edits), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert "Traceback" not in out.err
    assert len(_problem_lines(out.err)) == len(keys), out.err
    assert sorted(_keys(out.err, path)) == sorted(keys), out.err


def test_problem_lines_say_what_was_expected_and_what_came(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "words.toml"
    edits = [
        ("k = 2.0", "kk = 2.0"),
        ("radius_m = 1.0", "radius_m = true"),
        ("goal_m = [0.8, 0.0, 0.0]", "goal_m = [0.8, 0.0]"),
    ]
    path.write_text(_edit(edits), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    lines = sorted(capsys.readouterr().err.splitlines())
    assert lines == [
        f"{path}: agents[0].goal_m: expected 3 finite numbers, got 2: [0.8, 0.0]",
        f"{path}: planner.kk: expected a known key of [planner] (did you mean k?), "
        "got an unknown key",
        f"{path}: world.radius_m: expected a positive number, got true (a boolean)",
    ]


def test_problems_of_several_files_are_all_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.toml"
    good.write_text(BASE, encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(_edit([("k = 2.0", "k = 0.0")]), encoding="utf-8")
    missing = tmp_path / "missing.toml"
    assert main(["validate", str(good), str(bad), str(missing)]) == 2
    out = capsys.readouterr()
    assert out.out == f"{good}: ok (2 agents)\n"
    err = out.err.splitlines()
    assert len(err) == 2
    assert err[0].startswith(f"{bad}: planner.k: expected a positive number")
    assert err[1].startswith(f"{missing}: (file): expected a readable TOML file")


def test_not_utf8(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(BASE.replace("valid", "v\xe4lid").encode("latin-1"))
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err.startswith(f"{path}: (file): expected UTF-8 text")


def test_all_shipped_scenarios_validate(capsys: pytest.CaptureFixture[str]) -> None:
    files = sorted((REPO / "scenarios").glob("*.toml"))
    assert main(["validate", *map(str, files)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(files)
    assert all(line.endswith(" agents)") for line in lines)


def _run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "atm_dnf", "validate", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize("case", ["not_toml", "many_problems_at_once", "unknown_agent_key"])
def test_subprocess_exit_code_2_without_traceback(case: str, tmp_path: Path) -> None:
    _, edits, keys = next(c for c in CASES if c[0] == case)
    path = tmp_path / f"{case}.toml"
    path.write_text(_edit(edits), encoding="utf-8")
    proc = _run_cli(str(path))
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert sorted(_keys(proc.stderr, path)) == sorted(keys)


def test_subprocess_valid_file_exit_0(tmp_path: Path) -> None:
    path = tmp_path / "ok.toml"
    path.write_text(BASE, encoding="utf-8")
    proc = _run_cli(str(path))
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, f"{path}: ok (2 agents)\n", "")


AIRCRAFT = sorted((REPO / "aircraft").glob("*.toml"))


@pytest.mark.parametrize("profile", AIRCRAFT, ids=[p.stem for p in AIRCRAFT])
def test_aircraft_profiles_validate(profile: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(profile)]) == 0
    assert capsys.readouterr().out == f"{profile}: ok (aircraft profile)\n"
