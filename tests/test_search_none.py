"""The search finds the known worst case of no resolution: a near-zero miss distance.

Flown straight, two aircraft pass at exactly their CPA miss distance, so the
minimum separation over the clearance is ``|miss| / (r_a + r_b)`` and its
minimum over the box is 0. Within 300 evaluations the search must get below
:data:`FOUND` (5 % of the clearance): head-on (2 parameters, 100 evaluations)
and random pairwise (4 parameters, 200 evaluations).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from atm_dnf.search.driver import run_search
from atm_dnf.search.spec import load_search_spec
from tests.search_specs import HEAD_ON, PAIRWISE, write_spec

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("search_none")]

FOUND = 0.05
"""Worst separation the search must reach [clearances]: 5 % of the clearance."""


@pytest.mark.parametrize(
    ("template", "budget"), [(HEAD_ON, 100), (PAIRWISE, 200)], ids=["head_on", "pairwise"]
)
def test_the_search_drives_no_resolution_to_a_collision(
    tmp_path: Path, template: str, budget: int
) -> None:
    path = write_spec(tmp_path, template, budget=budget, population=10, seed=3)
    spec = load_search_spec(path)
    outcome = run_search(spec, tmp_path / "out", jobs=2, figures=False)
    worst = outcome.worst["none"]
    assert worst is not None
    assert len(outcome.rows) == budget <= 300
    assert worst.objective < FOUND, worst
    summary = json.loads((tmp_path / "out" / "search_summary.json").read_text())
    entry = summary["resolvers"]["none"]
    assert entry["worst"]["objective"] == worst.objective
    assert entry["worst"]["reproduced"] is True
    assert summary["budget_used"] == {"none": budget}
    if template is HEAD_ON:  # straight flight: the separation is the miss distance
        for row in outcome.rows:
            miss = math.hypot(row.values["miss_horizontal_m"], row.values["miss_vertical_m"])
            assert row.objective == pytest.approx(miss / 0.1, rel=1e-6, abs=1e-9)
