"""Batch reports on hand-built batch folders: statistics, twin deviation, figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import statistics
from analysis.batch_plots import plot_batch, wilson_interval
from analysis.reports import collect, compare, confidence_interval, groups, write_reports

T_975_DOF2 = 4.302652729911275  # scipy.stats.t.ppf(0.975, 2), from tables: 4.303
T_975_DOF9 = 2.262157162798205  # scipy.stats.t.ppf(0.975, 9), from tables: 2.262


def _summary() -> pd.DataFrame:
    rows = []
    for k, (resolver, value, status) in enumerate(
        [("dnf", 1.0, "ok"), ("dnf", 2.0, "ok"), ("dnf", 3.0, "ok"), ("dnf", 99.0, "failed"),
         ("none", 0.5, "ok")]
    ):  # fmt: skip
        rows.append(
            {
                "run_id": f"{k:016d}",
                "source": "s",
                "kind": "head_on",
                "index": k,
                "encounter": f"e{k}",
                "model": "kinematic",
                "seed": 0,
                "planner.resolver": resolver,
                "geom.t_cpa_s": 1.0,
                "status": status,
                "reason": "",
                "wall_time_s": 0.1 * k,
                "min_separation_m": value,
            }
        )
    return pd.DataFrame(rows)


def test_groups_mean_std_and_t_interval() -> None:
    g = groups(_summary())
    dnf = g[(g["planner.resolver"] == "dnf") & (g["metric"] == "min_separation_m")].iloc[0]
    assert dnf["runs"] == 4 and dnf["failed"] == 1 and dnf["count"] == 3  # failed run excluded
    assert dnf["mean"] == pytest.approx(2.0, abs=1e-12)
    assert dnf["std"] == pytest.approx(1.0, abs=1e-12)
    half = T_975_DOF2 / math.sqrt(3.0)
    assert dnf["ci95_low"] == pytest.approx(2.0 - half, abs=1e-9)
    assert dnf["ci95_high"] == pytest.approx(2.0 + half, abs=1e-9)
    none = g[(g["planner.resolver"] == "none") & (g["metric"] == "min_separation_m")].iloc[0]
    assert none["count"] == 1 and math.isnan(none["std"]) and math.isnan(none["ci95_low"])
    # labels, geometry and wall time are not metrics
    assert set(g["metric"]) == {"min_separation_m"}
    assert all(math.isnan(v) for v in confidence_interval(np.array([5.0])))


def test_wilson_interval_known_value() -> None:
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4)
    assert hi == pytest.approx(0.7634, abs=1e-4)


def _fake_run(out: Path, ident: str, model: str, offset: float) -> None:
    folder = out / "runs" / ident
    folder.mkdir(parents=True)
    t = np.arange(0.0, 2.0, 0.1)
    rows = [
        {"t_s": tk, "agent": a, "x_m": tk + (offset if a == "A1" else 0.0), "y_m": 5.0 * j,
         "z_m": 0.0, "active": True}
        for tk in t for j, a in enumerate(["A1", "A2"])
    ]  # fmt: skip
    pd.DataFrame(rows).to_csv(folder / "states.csv", index=False)
    labels = {"source": "g", "kind": "crossing", "index": 0, "encounter": "e0", "model": model,
              "seed": 0, "planner.resolver": "dnf"}  # fmt: skip
    metrics = {"min_separation_m": 5.0, "min_separation_norm": 50.0, "los_dnf_count": 0.0}
    record = {"run_id": ident, "labels": labels, "geometry": {"t_cpa_s": 1.0}, "status": "ok",
              "reason": "", "wall_time_s": 1.0, "metrics": metrics}  # fmt: skip
    (folder / "batch_run.json").write_text(json.dumps(record), encoding="utf-8")


def test_six_dof_runs_get_their_deviation_from_the_kinematic_twin(tmp_path: Path) -> None:
    _fake_run(tmp_path, "bbbb", "kinematic", 0.0)
    _fake_run(tmp_path, "aaaa", "jsbsim", 3.0)  # A1 flies 3 m ahead in the 6-DOF run
    plan = {"grid_keys": ["planner.resolver"], "runs": [{"run_id": "aaaa"}, {"run_id": "bbbb"}]}
    (tmp_path / "batch_plan.json").write_text(json.dumps(plan), encoding="utf-8")
    df = collect(tmp_path)
    assert df["run_id"].tolist() == ["aaaa", "bbbb"]  # sorted by id
    six = df[df["model"] == "jsbsim"].iloc[0]
    assert six["deviation_rms_m"] == pytest.approx(3.0, abs=1e-12)
    assert six["deviation_max_m"] == pytest.approx(3.0, abs=1e-12)
    assert math.isnan(df[df["model"] == "kinematic"].iloc[0]["deviation_rms_m"])
    assert df.iloc[0]["los_dnf_any"] == 0.0
    written = write_reports(tmp_path)
    names = {p.name for p in written}
    assert {"batch_summary.csv", "batch_groups.csv", "kin_vs_6dof_deviation.png"} <= names
    assert "min_separation.png" in names
    assert "los_rate_vs_latency.png" not in names  # latency did not vary


def test_los_rate_against_latency_figure(tmp_path: Path) -> None:
    df = _summary().assign(
        **{"surveillance.latency_s": [0.0, 0.5, 0.0, 0.5, 0.0], "los_dnf_any": [0, 1, 0, 1, 1],
           "min_separation_norm": [2.0, 0.5, 3.0, 0.2, 0.1]}
    )  # fmt: skip
    names = {p.name for p in plot_batch(df, tmp_path)}
    assert names == {"los_rate_vs_latency.png", "min_separation.png"}
    assert (tmp_path / "los_rate_vs_latency.png").stat().st_size > 1000


def test_t_interval_of_equal_values_is_the_value() -> None:
    """Zero spread: the interval collapses onto the mean (scipy's t needs a positive scale)."""
    lo, hi = confidence_interval(np.array([3.25, 3.25, 3.25]))
    assert lo == hi == 3.25


def test_t_interval_matches_the_textbook_formula() -> None:
    """mean +- t_{0.975, n-1} s / sqrt(n) for a seeded sample (n = 10)."""
    x = np.random.default_rng(9).normal(5.0, 2.0, size=10)
    half = T_975_DOF9 * float(np.std(x, ddof=1)) / math.sqrt(10.0)
    lo, hi = confidence_interval(x)
    assert lo == pytest.approx(float(np.mean(x)) - half, abs=1e-12)
    assert hi == pytest.approx(float(np.mean(x)) + half, abs=1e-12)


def _paired_summary() -> pd.DataFrame:
    """12 encounters x (dnf, mvp) from two generators; losses: mvp alone loses 5, dnf alone 0."""
    rows = []
    for k in range(12):
        for resolver in ("dnf", "mvp"):
            lost = resolver == "mvp" and k < 5
            rows.append(
                {
                    "run_id": f"{k:08d}{resolver}",
                    "source": "g1" if k < 6 else "g2",
                    "kind": "random_pairwise",
                    "index": k,
                    "encounter": f"e{k}",
                    "model": "kinematic",
                    "seed": 0,
                    "planner.resolver": resolver,
                    "status": "ok",
                    "reason": "",
                    "wall_time_s": 1.0,
                    "los_dnf_any": float(lost),
                    "min_separation_m": 10.0 + k + (2.0 if resolver == "dnf" else 0.0),
                    "reached_goal_fraction": 1.0 if k % 3 else 0.5,
                }
            )
    return pd.DataFrame(rows)


def test_every_interval_of_a_zero_one_measure_is_within_zero_and_one() -> None:
    g = groups(_paired_summary())
    binary = g[g["metric"].isin(["los_dnf_any", "reached_goal_fraction"])]
    assert len(binary) == 2 * 2 * 2 + 2 * 2  # 2 sources + "all", 2 resolvers, 2 measures
    assert ((binary["ci95_low"] >= 0.0) & (binary["ci95_high"] <= 1.0)).all()
    assert set(g[g["metric"] == "los_dnf_any"]["interval_method"]) == {"wilson"}
    overall = g[(g["source"] == "all") & (g["metric"] == "los_dnf_any")]
    mvp = overall[overall["planner.resolver"] == "mvp"].iloc[0]
    assert mvp["count"] == 12 and mvp["mean"] == pytest.approx(5.0 / 12.0, abs=1e-15)
    lo, hi = statistics.wilson_interval(5, 12)
    assert mvp["ci95_low"] == pytest.approx(lo, abs=1e-9)
    assert mvp["ci95_high"] == pytest.approx(hi, abs=1e-9)


def test_batch_compare_pairs_the_encounters() -> None:
    c = compare(_paired_summary())
    loss = c[c["measure"] == "los_dnf_any"].iloc[0]
    assert (loss["resolver_a"], loss["resolver_b"], loss["n_pairs"]) == ("dnf", "mvp", 12)
    assert loss["test"] == "mcnemar_exact" and (loss["only_a"], loss["only_b"]) == (0, 5)
    assert loss["p_value"] == pytest.approx(2.0 / 32.0, abs=1e-15)  # 2 x (1/2)^5
    sep = c[c["measure"] == "min_separation_m"].iloc[0]
    assert sep["mean_difference"] == pytest.approx(2.0, abs=1e-12)
    assert sep["ci95_low"] == sep["ci95_high"] == pytest.approx(2.0, abs=1e-12)
    assert sep["test"] == "wilcoxon_signed_rank"
