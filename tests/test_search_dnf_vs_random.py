"""On the DNF, the search's worst separation is at least as bad as uniform random sampling's.

Same box (random pairwise, paper world, 4 parameters), same budget
(:data:`BUDGET` evaluations, :data:`POPULATION` per batch), three seeds;
the mean over the seeds of the worst separation found by differential
evolution must not exceed that of uniform sampling (``method = "random"``).
The numbers are printed (``pytest -s``) and quoted in docs/encounter-studies.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from atm_dnf.search.driver import run_search
from atm_dnf.search.spec import load_search_spec
from tests.search_specs import PAIRWISE, write_spec

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("search_dnf")]

BUDGET, POPULATION = 60, 6
SEEDS = (1, 2, 3)


def _worst(tmp_path: Path, method: str, seed: int) -> float:
    path = write_spec(
        tmp_path,
        PAIRWISE,
        resolvers='["dnf"]',
        budget=BUDGET,
        population=POPULATION,
        seed=seed,
        method=method,
        rate=50,
        name=f"{method}_{seed}.toml",
    )
    outcome = run_search(
        load_search_spec(path), tmp_path / f"{method}_{seed}", jobs=2, figures=False
    )
    assert len(outcome.rows) == BUDGET
    worst = outcome.worst["dnf"]
    assert worst is not None
    return worst.objective


def test_the_search_finds_worse_dnf_encounters_than_random_sampling(tmp_path: Path) -> None:
    searched = np.array([_worst(tmp_path, "differential_evolution", s) for s in SEEDS])
    sampled = np.array([_worst(tmp_path, "random", s) for s in SEEDS])
    print(f"DNF worst separation [clearances], seeds {SEEDS}, {BUDGET} evaluations each:")
    print(f"  differential evolution {searched.round(4).tolist()} mean {searched.mean():.4f}")
    print(f"  uniform random         {sampled.round(4).tolist()} mean {sampled.mean():.4f}")
    assert searched.mean() <= sampled.mean()
