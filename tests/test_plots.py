"""Figures of a run folder from a synthetic states table (no simulator involved)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis.plots import (
    pair_distances,
    plot_pair_distances,
    plot_phi_and_v,
    plot_run_folder,
    plot_trajectories_3views,
)

MIN_PNG_BYTES = 10_000  # a figure with content, not an empty canvas
DISTANCE_TOL = 1e-12  # [m]

AGENTS = ("A1", "A2", "A3")
GOALS = {"A1": (0.8, 0.0, -0.2), "A2": (0.0, 0.8, 0.1), "A3": (-0.6, -0.5, 0.0)}
RADIUS_M = 0.05


def synthetic_states(n_times: int = 201, seed: int = 0) -> pd.DataFrame:
    """states.csv-like rows: three agents curving from their starts to their goals."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, n_times)
    s = 1.0 - np.exp(-t / 2.5)  # progress 0 -> ~1
    rows = []
    phis = {}
    for i, agent in enumerate(AGENTS):
        goal = np.array(GOALS[agent])
        start = -goal + rng.normal(0.0, 0.02, 3)
        bend = np.array([-goal[1], goal[0], 0.3]) * 0.4 * np.sin(np.pi * s)[:, None]
        pos = start + (goal - start) * s[:, None] + bend
        phis[agent] = np.exp(-t / (1.5 + 0.5 * i)) * (0.9 + 0.1 * np.cos(t))
        for k in range(n_times):
            rows.append(
                {
                    "t_s": t[k],
                    "agent": agent,
                    "x_m": pos[k, 0],
                    "y_m": pos[k, 1],
                    "z_m": pos[k, 2],
                    "bank_rad": 0.0,
                    "elevation_rad": 0.0,
                    "azimuth_rad": 0.0,
                    "u_mps": 0.1,
                    "omega_bank_radps": 0.0,
                    "omega_elevation_radps": 0.0,
                    "omega_azimuth_radps": 0.0,
                    "phi": phis[agent][k],
                    "speed_mps": 0.1,
                    "active": True,
                    "saturated": False,
                }
            )
    df = pd.DataFrame(rows)
    v = sum(phis[a] / (1.0 - phis[a] + 1e-9) for a in AGENTS)
    df["lyapunov"] = np.tile(v, len(AGENTS)).reshape(len(AGENTS), -1).ravel()
    return df


@pytest.fixture(scope="module")
def states() -> pd.DataFrame:
    return synthetic_states()


def _check_png(path: Path, size_px: tuple[int, int]) -> None:
    assert path.is_file()
    assert path.stat().st_size > MIN_PNG_BYTES
    with Image.open(path) as image:
        assert image.size == size_px


def test_trajectories_figure(states: pd.DataFrame, tmp_path: Path) -> None:
    out = plot_trajectories_3views(
        states, GOALS, tmp_path / "t.png", world_radius_m=1.0, dpi=80, size_in=(15.0, 5.0)
    )
    assert out == tmp_path / "t.png"
    _check_png(out, (1200, 400))


def test_pair_distance_figure(states: pd.DataFrame, tmp_path: Path) -> None:
    clearance = {(a, b): 2 * RADIUS_M for a, b in itertools.combinations(AGENTS, 2)}
    out = plot_pair_distances(states, clearance, tmp_path / "d.png", dpi=100, size_in=(9.0, 5.0))
    _check_png(out, (900, 500))
    mixed = {("A2", "A1"): 0.1, ("A1", "A3"): 0.2}  # reversed key, a missing pair
    _check_png(plot_pair_distances(states, mixed, tmp_path / "m.png", dpi=50), (500, 280))


def test_phi_and_v_figure(states: pd.DataFrame, tmp_path: Path) -> None:
    out = plot_phi_and_v(states, tmp_path / "p.png", dpi=100, size_in=(8.0, 6.0))
    _check_png(out, (800, 600))


def test_pair_distances_are_centre_distances(states: pd.DataFrame) -> None:
    t, d = pair_distances(states)
    assert list(d) == [("A1", "A2"), ("A1", "A3"), ("A2", "A3")]
    assert t.shape == (201,)
    a1 = states[states.agent == "A1"][["x_m", "y_m", "z_m"]].to_numpy()
    a3 = states[states.agent == "A3"][["x_m", "y_m", "z_m"]].to_numpy()
    np.testing.assert_allclose(d[("A1", "A3")], np.linalg.norm(a1 - a3, axis=1), atol=DISTANCE_TOL)


def test_plot_run_folder(states: pd.DataFrame, tmp_path: Path) -> None:
    states.to_csv(tmp_path / "states.csv", index=False)
    pairs = pd.DataFrame(
        [
            {"agent_a": a, "agent_b": b, "min_separation_m": 0.5, "time_of_min_s": 1.0,
             "clearance_m": 2 * RADIUS_M, "violated": False}
            for a, b in itertools.combinations(AGENTS, 2)
        ]
    )  # fmt: skip
    pairs.to_csv(tmp_path / "pairs.csv", index=False)
    scenario = {
        "name": "synthetic",
        "world": {"radius_m": 1.0},
        "agents": [{"id": a, "radius_m": RADIUS_M, "goal_m": list(GOALS[a])} for a in AGENTS],
    }
    (tmp_path / "manifest.json").write_text(json.dumps({"scenario": scenario}), encoding="utf-8")
    paths = plot_run_folder(tmp_path, dpi=60)
    assert [p.name for p in paths] == ["trajectories.png", "pair_distances.png", "phi_v.png"]
    for p in paths:
        assert p.parent == tmp_path / "plots"
        assert p.stat().st_size > MIN_PNG_BYTES


def test_no_pyplot_state(tmp_path: Path) -> None:
    """Making run and batch figures must not import pyplot (no global figure registry).

    Checked in a fresh interpreter, since any other test may have imported pyplot here.
    """
    code = (
        "import sys, numpy as np, pandas as pd\n"
        "import analysis.plots, analysis.batch_plots\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=Path(__file__).resolve().parent.parent,
    )
    assert proc.returncode == 0, proc.stderr
