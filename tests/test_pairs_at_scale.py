"""Pair outputs at scale: the near-pair path agrees with the all-pairs path.

Up to ``ALL_PAIRS_MAX_AGENTS`` aircraft the pair functions of
:mod:`atm_dnf.run.summary` evaluate every pair; beyond, only the pairs that came
within ``PAIR_REACH_CLEARANCES`` clearances. Forced onto the near-pair path with a
reach that covers every pair, the shipped scenarios give byte-identical
``pairs.csv``, ``summary.csv`` and ``events.csv``; with the default reach the rows
are exactly the all-pairs rows of the pairs within reach.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.run.summary import (
    PAIR_REACH_CLEARANCES,
    min_separation,
    near_pair_samples,
    pair_distances,
    separation_events,
    summarise_pairs,
)
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario
from benchmarks.scenes import constant_density_sphere

EVERY_PAIR = 1e12
"""A reach [clearances] that covers every pair of any shipped scenario."""

EVERY_AGENT = 10**9
"""An ``all_pairs_max_agents`` that keeps every run on the all-pairs path."""

SHIPPED = (
    "crossing_90deg",
    "headon_2agents",
    "relations_3agents",
    "ring_6agents",
    "seed_4agents",
    "vertical_3agents",
)


def _csv(frame: pd.DataFrame) -> str:
    buffer = io.StringIO()
    frame.to_csv(buffer, index=False)
    return buffer.getvalue()


def _events(result: RunResult, scale: bool) -> list[tuple[float, str, str, str]]:
    limit = 0 if scale else EVERY_AGENT
    return separation_events(
        result.scenario, result.t_s, result.position_m, result.active, all_pairs_max_agents=limit
    )


def _pairs(result: RunResult, scale: bool, reach: float) -> pd.DataFrame:
    limit = 0 if scale else EVERY_AGENT
    sc = result.scenario
    return summarise_pairs(
        sc,
        result.t_s,
        result.position_m,
        result.active,
        all_pairs_max_agents=limit,
        reach_clearances=reach,
    )


def _pairs_reference(result: RunResult) -> pd.DataFrame:
    """``pairs.csv`` as every pair's row, one at a time (the code before the near-pair path)."""
    sc = result.scenario
    ids = [a.id for a in sc.agents]
    radius = [a.radius_m for a in sc.agents]
    pairs, dist = pair_distances(result.position_m)
    rows = []
    for p, (a, b) in enumerate(pairs):
        d = np.where(result.active[:, a] & result.active[:, b], dist[:, p], np.inf)
        k = int(np.argmin(d))
        clearance = float(radius[a] + radius[b])
        rows.append(
            {
                "agent_a": ids[a],
                "agent_b": ids[b],
                "min_distance_m": float(d[k]),
                "time_of_min_s": float(result.t_s[k]) if np.isfinite(d[k]) else float("nan"),
                "clearance_m": clearance,
                "violated": bool(d[k] < clearance),
            }
        )
    return pd.DataFrame(rows, columns=list(_pairs(result, False, EVERY_PAIR).columns))


@pytest.fixture(scope="module", params=SHIPPED)
def shipped(request: pytest.FixtureRequest) -> RunResult:
    scenario = load_scenario(scenarios_dir() / f"{request.param}.toml")
    return Simulation(scenario).run()


def test_shipped_pairs_csv_is_byte_identical_on_the_near_pair_path(shipped: RunResult) -> None:
    assert _csv(_pairs(shipped, True, EVERY_PAIR)) == _csv(_pairs(shipped, False, EVERY_PAIR))


def test_shipped_pairs_csv_is_byte_identical_to_the_row_by_row_reference(
    shipped: RunResult,
) -> None:
    reference = _csv(_pairs_reference(shipped))
    sc = shipped.scenario
    assert _csv(summarise_pairs(sc, shipped.t_s, shipped.position_m, shipped.active)) == reference


def test_shipped_min_separation_is_bit_identical_on_the_tree_path(shipped: RunResult) -> None:
    everything = min_separation(shipped.position_m, shipped.active)
    tree = min_separation(shipped.position_m, shipped.active, all_pairs_max_agents=0)
    np.testing.assert_array_equal(tree, everything)  # tolerance: none, bit for bit


def test_shipped_events_are_identical_on_the_near_pair_path(shipped: RunResult) -> None:
    assert _events(shipped, True) == _events(shipped, False)


def _crowded_run() -> RunResult:
    """80 aircraft on a constant-density sphere: some pairs within reach, most not."""
    scenario: Scenario = constant_density_sphere(80, duration_s=20.0, hz=10, spacing_m=1500.0)
    return Simulation(scenario).run()


@pytest.fixture(scope="module")
def crowded() -> RunResult:
    return _crowded_run()


def test_near_pairs_are_exactly_the_all_pairs_rows_within_reach(crowded: RunResult) -> None:
    everything = _pairs(crowded, False, PAIR_REACH_CLEARANCES)
    near = _pairs(crowded, True, PAIR_REACH_CLEARANCES)
    within = everything[
        everything["min_distance_m"] <= PAIR_REACH_CLEARANCES * everything["clearance_m"]
    ]
    assert 0 < len(near) < len(everything)
    assert _csv(near) == _csv(within.reset_index(drop=True))


def test_near_pair_samples_hold_every_sample_within_reach(crowded: RunResult) -> None:
    radius = np.array([a.radius_m for a in crowded.scenario.agents])
    near = near_pair_samples(crowded.position_m, crowded.active, radius, PAIR_REACH_CLEARANCES)
    pairs, dist = pair_distances(crowded.position_m)
    both = crowded.active[:, pairs[:, 0]] & crowded.active[:, pairs[:, 1]]
    reach = PAIR_REACH_CLEARANCES * (radius[pairs[:, 0]] + radius[pairs[:, 1]])
    k, p = np.nonzero(both & (dist <= reach[None, :]))
    expected = sorted(zip(pairs[p, 0], pairs[p, 1], k, dist[k, p], strict=True))
    got = list(zip(near.a, near.b, near.k, near.distance_m, strict=True))
    assert got == expected  # tolerance: none, the same distances bit for bit


def test_min_separation_tree_path_equals_all_pairs(crowded: RunResult) -> None:
    everything = min_separation(
        crowded.position_m, crowded.active, all_pairs_max_agents=EVERY_AGENT
    )
    tree = min_separation(crowded.position_m, crowded.active, all_pairs_max_agents=0)
    np.testing.assert_array_equal(tree, everything)


def test_events_of_the_crowded_run_are_identical(crowded: RunResult) -> None:
    assert _events(crowded, True) == _events(crowded, False)
