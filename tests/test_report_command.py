"""``atm-dnf report``: the Markdown tables say what batch_groups.csv / batch_compare.csv say.

The two files are written by the real report functions (:mod:`analysis.reports`) from a
seeded, hand-built batch summary whose counts are known: the DNF loses the clearance in 1 of
20 encounters, "none" in 12, and only "none" loses it in 11 of the pairs.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.reports import COMPARE, GROUPS, compare, groups
from analysis.statistics import mcnemar_exact, wilson_interval
from atm_dnf.cli.main import main

ENCOUNTERS = 20
LOSSES = {"dnf": {3}, "none": {3, *range(8, 19)}}
"""Encounters in which each resolver loses the clearance (1 and 12 of 20)."""


def _summary() -> pd.DataFrame:
    rng = np.random.default_rng(11)
    rows = []
    for resolver, lost in LOSSES.items():
        for k in range(ENCOUNTERS):
            rows.append(
                {
                    "run_id": f"{resolver}{k:04d}",
                    "source": "random_pairwise",
                    "kind": "pairwise",
                    "index": k,
                    "encounter": f"e{k}",
                    "model": "kinematic",
                    "seed": 0,
                    "planner.resolver": resolver,
                    "status": "ok",
                    "reason": "",
                    "wall_time_s": 0.1,
                    "los_dnf_any": float(k in lost),
                    "reached_goal_all": 1.0,
                    "min_separation_norm": float(rng.uniform(0.5, 6.0)),
                }
            )
    return pd.DataFrame(rows)


@pytest.fixture()
def batch_dir(tmp_path: Path) -> Path:
    summary = _summary()
    groups(summary).to_csv(tmp_path / GROUPS, index=False)
    compare(summary).to_csv(tmp_path / COMPARE, index=False)
    return tmp_path


def _row(text: str, first_cells: str) -> list[str]:
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| {first_cells} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_rates_carry_their_counts_and_wilson_intervals(
    batch_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(batch_dir)]) == 0
    out = capsys.readouterr().out
    header = _row(out, "source")
    for resolver, lost in LOSSES.items():
        row = dict(zip(header, _row(out, f"random_pairwise | kinematic | {resolver}"), strict=True))
        k = len(lost)
        lo, hi = wilson_interval(k, ENCOUNTERS)
        rate = f"{100 * k / ENCOUNTERS:.1f} %, {100 * lo:.1f}-{100 * hi:.1f}"
        assert row["lost the clearance"] == f"{k} of {ENCOUNTERS} ({rate})"
        assert row["every aircraft reached its goal"].startswith(f"{ENCOUNTERS} of {ENCOUNTERS}")
        assert (row["runs"], row["failed"]) == (str(ENCOUNTERS), "0")
        mean = re.match(r"([0-9.]+) \[", row["closest approach [clearances]"])
        expected = _summary().query("`planner.resolver` == @resolver")["min_separation_norm"].mean()
        assert mean is not None and float(mean.group(1)) == pytest.approx(expected, rel=1e-3)


def test_the_paired_loss_comparison_is_the_exact_mcnemar_of_the_discordant_pairs(
    batch_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(batch_dir), "--measures", "los_dnf_any"]) == 0
    out = capsys.readouterr().out
    row = _row(out, "lost the clearance")
    assert row[2:5] == ["dnf", "none", str(ENCOUNTERS)]
    only_none = len(LOSSES["none"] - LOSSES["dnf"])
    assert row[8] == f"0 / {only_none}"
    assert row[9] == "mcnemar_exact"
    assert float(row[10]) == pytest.approx(mcnemar_exact(0, only_none), rel=0.05)  # 2 digits
    assert "closest approach" not in out  # only the measure asked for


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--measures", "no_such_metric"], "--measures: expected metrics of"),
        (["--measures", ","], "got none"),
    ],
)
def test_unknown_measures_are_one_line_and_exit_2(
    batch_dir: Path, capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    assert main(["report", str(batch_dir), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


def test_a_folder_without_reports_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected a batch folder with batch_groups.csv" in err[0]
    assert list(tmp_path.iterdir()) == []  # nothing written
