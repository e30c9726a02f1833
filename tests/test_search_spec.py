"""Search specs: invalid ones exit 2 with one line per problem before any run; valid ones load."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from atm_dnf.cli.main import main
from atm_dnf.errors import InputError
from atm_dnf.scenario.loader import read_toml
from atm_dnf.search.spec import is_search_spec, load_search_spec

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "scenarios" / "search" / "pairwise_min_separation.toml"

VALID = """
schema_version = 1
name = "spec_test"
[search]
generator = "random_pairwise"
resolvers = ["dnf", "none"]
model = "kinematic"
objective = "min_separation"
budget = 20
[search.params]
closing_speed_mps = [0.8, 1.0]
horizontal_speed_mps = [0.4, 0.6]
[search.box]
relative_bearing_deg = [120.0, 180.0]
miss_horizontal_m = [0.0, 0.15]
[search.optimiser]
population = 5
"""


LATENCY = '"surveillance.latency_s" = [{}, 1.0]'


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_valid_spec_loads_with_its_dimensions_and_overrides(tmp_path: Path) -> None:
    spec = load_search_spec(_spec(tmp_path, VALID), budget=30, seed=4)
    assert [d.name for d in spec.dimensions] == ["relative_bearing_deg", "miss_horizontal_m"]
    assert (spec.budget, spec.seed, spec.population, spec.generations) == (30, 4, 5, 6)
    assert spec.resolvers == ("dnf", "none")
    other = load_search_spec(_spec(tmp_path, VALID), budget=30, seed=5)
    assert other.content_hash != spec.content_hash  # the seed is part of the search's identity


def test_the_shipped_spec_is_a_search_spec_and_valid() -> None:
    assert is_search_spec(read_toml(SHIPPED))
    assert not is_search_spec(read_toml(REPO / "scenarios" / "headon_c172p.toml"))
    spec = load_search_spec(SHIPPED)
    assert set(spec.resolvers) == {"dnf", "mvp", "none"}
    assert spec.params["speed_policy"] == "flyable"


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("relative_bearing_deg = [120.0, 180.0]", "bearing_deg = [120.0, 180.0]", "bearing_deg"),
        ("miss_horizontal_m = [0.0, 0.15]", "miss_horizontal_m = [0.15, 0.15]", "non-empty box"),
        ("relative_bearing_deg = [120.0, 180.0]", "relative_bearing_deg = [120.0, 270.0]", "range"),
        ("miss_horizontal_m = [0.0, 0.15]", "t_cpa_s = [-1.0, 1.0]", "t_cpa_s"),
        ('objective = "min_separation"', 'objective = "model_deviation"', "search.model"),
        (LATENCY.format(0.0), LATENCY.format(-1.0), "latency"),
    ],
    ids=["unknown", "empty_box", "bearing_range", "t_cpa_range", "two_models", "scenario_key"],
)
def test_an_invalid_spec_exits_2_with_one_line_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, key: str
) -> None:
    text = VALID.replace("[search.box]", "[search.box]\n" + LATENCY.format(0.0))
    assert old in text
    path = _spec(tmp_path, text.replace(old, new))
    out = tmp_path / "out"
    code = main(["search", str(path), "--out", str(out), "--jobs", "1"])
    lines = capsys.readouterr().err.strip().splitlines()
    lines = [line for line in lines if not line.startswith("search ")]
    assert code == 2
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: ") and key in lines[0], lines[0]
    assert not out.exists()  # nothing ran, nothing was written


def test_an_empty_box_table_is_one_problem(tmp_path: Path) -> None:
    text = VALID.replace("relative_bearing_deg = [120.0, 180.0]\n", "").replace(
        "miss_horizontal_m = [0.0, 0.15]\n", ""
    )
    with pytest.raises(InputError) as err:
        load_search_spec(_spec(tmp_path, text))
    assert len(err.value.problems) == 1
    assert "search.box: expected at least one searched parameter" in err.value.problems[0]


def test_every_problem_of_a_spec_is_reported_at_once(tmp_path: Path) -> None:
    text = VALID.replace('model = "kinematic"', 'model = "both"').replace(
        'resolvers = ["dnf", "none"]', 'resolvers = ["dnf", "tcas"]'
    )
    with pytest.raises(InputError) as err:
        load_search_spec(_spec(tmp_path, "colour = 3\n" + text))
    keys = [line.split(": ")[1] for line in err.value.problems]
    # both models need a 6-DOF-ready encounter: the generator's own lines come too
    assert keys == [
        "colour",
        "search.resolvers",
        "search.model",
        "search.params.speed_policy",
        "search.params.aircraft",
    ], err.value.problems


def test_an_unreachable_scheduler_is_one_line_and_nothing_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as probe:  # a loopback port where nothing listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    out = tmp_path / "out"
    code = main(
        ["search", str(SHIPPED), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"]
    )
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert not out.exists()
    assert [line for line in lines if "--scheduler" in line] == [lines[-1]]
