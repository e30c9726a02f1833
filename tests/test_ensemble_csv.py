"""The run folder's CSV writer gives pandas' bytes (``DataFrame.to_csv(path, index=False)``).

Every table of real runs (the shipped kinematic scenarios, shortened, and pairwise
encounters of the three resolvers) and frames of edge values (NaN, infinities,
signed zeros, extreme magnitudes, integers, booleans, empty strings and strings
that need quoting) are written both ways and compared byte for byte.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from atm_dnf.batch import load_study
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import (
    PAIRS_RENAMED,
    events_frame,
    separation_frame,
    states_frame,
    summary_frame,
    write_csv,
)
from atm_dnf.run.monitors import monitors_frame
from atm_dnf.run.simulation import Simulation
from atm_dnf.run.summary import summarise_pairs
from atm_dnf.scenario.loader import load_scenario

SHIPPED = ("seed_4agents", "headon_2agents", "ring_6agents", "vertical_3agents")
SHORT_S = 1.5  # [s] of each shipped scenario
PAIRWISE_RUNS = 6
EDGE_SEED = 7
EDGE_ROWS = 2000


def _runs() -> list[Simulation]:
    scenarios = []
    for name in SHIPPED:
        sc = load_scenario(scenarios_dir() / f"{name}.toml")
        sim = dataclasses.replace(sc.simulation, duration_s=SHORT_S)
        scenarios.append(dataclasses.replace(sc, simulation=sim))
    study = load_study(scenarios_dir() / "studies" / "pairwise_random.toml")
    scenarios += [r.scenario for r in study.runs[:PAIRWISE_RUNS]]
    return [Simulation(sc) for sc in scenarios]


def _same_bytes(frame: pd.DataFrame, tmp_path: Path, name: str) -> None:
    mine, theirs = tmp_path / f"{name}.mine.csv", tmp_path / f"{name}.pandas.csv"
    write_csv(frame, mine)
    frame.to_csv(theirs, index=False)
    assert mine.read_bytes() == theirs.read_bytes(), name


@pytest.mark.slow
def test_every_table_of_real_runs_is_written_as_pandas_writes_it(tmp_path: Path) -> None:
    for k, simulation in enumerate(_runs()):
        result = simulation.run()
        pairs = summarise_pairs(result.scenario, result.t_s, result.position_m, result.active)
        tables = {
            "states": states_frame(result),
            "summary": summary_frame(result),
            "pairs": pairs.rename(columns=PAIRS_RENAMED),
            "separation": separation_frame(result),
            "events": events_frame(result),
            "monitors": monitors_frame(result),
        }
        for name, frame in tables.items():
            _same_bytes(frame, tmp_path, f"{k}-{name}")


def test_edge_values_are_written_as_pandas_writes_them(tmp_path: Path) -> None:
    rng = np.random.default_rng(EDGE_SEED)
    special = [np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, 1.7976931348623157e308, 1e16, 1e-5]
    floats = rng.standard_normal(EDGE_ROWS) * 10.0 ** rng.uniform(-30, 30, EDGE_ROWS)
    floats[: len(special)] = special
    frame = pd.DataFrame(
        {
            "x_m": floats,
            "n": rng.integers(-(10**12), 10**12, EDGE_ROWS),
            "flag": rng.random(EDGE_ROWS) < 0.5,
            "agent": rng.choice(["A1", "", "b_2", "ü"], EDGE_ROWS),
            "rounded": np.round(rng.standard_normal(EDGE_ROWS), 3),
        }
    )
    _same_bytes(frame, tmp_path, "plain")
    _same_bytes(frame.iloc[:0], tmp_path, "empty")  # the header only
    quoted = frame.assign(detail=rng.choice(["a, b", 'say "x"', "plain"], EDGE_ROWS))
    _same_bytes(quoted, tmp_path, "quoted")  # goes to pandas
    mixed = frame.assign(agent=[None if i % 3 else f"A{i}" for i in range(EDGE_ROWS)])
    _same_bytes(mixed, tmp_path, "none")
    _same_bytes(frame[["agent"]], tmp_path, "one_column")
