"""Batch reports: ``batch_summary.csv``, ``batch_groups.csv`` and the batch figures.

Pipeline position: ``DIR/runs/<id>/ (run folders + batch_run.json)
--analysis--> DIR/batch_summary.csv, DIR/batch_groups.csv, DIR/plots/``.
Reads files only.

* ``batch_summary.csv``: one row per run of the plan (``batch_plan.json``)
  that has finished, sorted by run id: ``run_id``, the run's labels
  (``source, kind, index, encounter, model, seed`` and one column per grid
  key, named by its dotted key), its generator geometry (``geom.*``),
  ``status, reason, wall_time_s`` and every metric of
  :func:`analysis.metrics.run_metrics`, plus ``los_<name>_any`` (0/1) and,
  for a 6-DOF run whose kinematic twin (same labels but the model) also
  ran, ``deviation_rms_m`` / ``deviation_max_m`` against it.
  ``minima_reason`` says why the ICAO, DO-365 and NMAC columns of a run are
  empty (not at physical scale, :func:`analysis.metrics.physical_scale_reason`).
* ``batch_groups.csv``: per parameter setting (``source, model`` and the
  grid keys) and per metric: ``runs`` (in the setting), ``failed``,
  ``count`` (finite values over ok runs), ``mean``, ``std`` (ddof 1) and the
  95 % interval ``ci95_low, ci95_high`` by ``interval_method``
  (:mod:`analysis.statistics`): Wilson for 0/1 measures (always within
  [0, 1]), bootstrap percentile for ``*_fraction`` measures, Student t
  otherwise. When the batch has more than one source, the same rows follow
  with ``source = "all"`` (every generator and scenario file together: one
  overall row per resolver and metric).
* ``batch_compare.csv``: one row per (``measure, resolver_a, resolver_b``)
  and per setting of the other grid keys, over the encounters flown by both
  (same labels but the resolver, both ok, both finite): ``n_pairs``,
  ``mean_a, mean_b``, ``mean_difference`` (a - b) and its interval
  ``ci95_low, ci95_high`` (``interval_method``), ``test`` (exact McNemar for
  0/1 measures such as losses of separation, Wilcoxon signed-rank otherwise),
  ``p_value``, and for 0/1 measures the discordant counts ``only_a, only_b``.

Row orders are deterministic, so a local batch and a Dask batch of the same
study give identical files apart from ``wall_time_s``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.metrics import MINIMA, model_deviation, physical_scale_reason, run_metrics
from atm_dnf.run.reader import (
    RunFolder,
    is_complete,
    read_batch_record,
    read_manifest,
    read_run_folder,
    read_table,
)

SUMMARY = "batch_summary.csv"
GROUPS = "batch_groups.csv"
COMPARE = "batch_compare.csv"
RESOLVER = "planner.resolver"
ALL_SOURCES = "all"
LABELS = ("source", "kind", "index", "encounter", "model", "seed")
NOT_METRICS = {"run_id", "status", "reason", "wall_time_s", "minima_reason", *LABELS}


def folder_metrics(folder: Path | RunFolder) -> dict[str, float]:
    """Metrics of one run folder (the batch worker's post-processing step).

    Parameters
    ----------
    folder : Path or RunFolder
        A written run folder (read back here), or what the writer returned
        (:func:`atm_dnf.run.folder.write_run_tables`: the same tables in memory, so
        nothing is re-read; the metrics are equal either way, tested).
    """
    run = folder if isinstance(folder, RunFolder) else read_run_folder(folder)
    out = run_metrics(run.states, run.summary, run.manifest)
    out["guard_activations"] = float(run.manifest.get("guard_activations", 0))
    return out


def _plan(out: Path) -> tuple[list[str], list[str] | None]:
    """(grid keys, planned run ids or None) from ``batch_plan.json``."""
    try:
        plan = json.loads((out / "batch_plan.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return [], None
    return list(plan.get("grid_keys", [])), [r["run_id"] for r in plan.get("runs", [])]


def collect(out: Path, *, recompute: bool = False) -> pd.DataFrame:
    """One row per finished run of the batch in ``out`` (see the module docstring).

    ``recompute`` measures every complete run folder again with this code
    instead of using the metrics its record holds.
    """
    grid_keys, planned = _plan(out)
    runs = out / "runs"
    ids = sorted(p.name for p in runs.iterdir() if p.is_dir()) if runs.is_dir() else []
    if planned is not None:
        wanted = set(planned)
        ids = [i for i in ids if i in wanted]
    rows = []
    for ident in ids:
        folder = runs / ident
        record = read_batch_record(folder)
        if not record:
            continue
        row: dict[str, Any] = {"run_id": ident}
        labels = record.get("labels", {})
        for key in LABELS:
            row[key] = labels.get(key)
        for key in grid_keys:
            row[key] = _cell(labels.get(key))
        for key, value in record.get("geometry", {}).items():
            row[f"geom.{key}"] = value
        row["status"] = record.get("status")
        row["reason"] = record.get("reason", "")
        row["wall_time_s"] = record.get("wall_time_s")
        metrics = {} if recompute else (record.get("metrics") or {})
        if is_complete(folder):
            row["minima_reason"] = physical_scale_reason(read_manifest(folder))
        if not metrics and is_complete(folder):
            try:
                metrics = folder_metrics(folder)
            except Exception:  # a broken partial folder: keep the row without metrics
                metrics = {}
        for key, value in metrics.items():
            row[key] = _number(value)
        for m in MINIMA:
            key = f"los_{m}_count"
            if key in row:
                row[f"los_{m}_any"] = float(row[key] > 0) if row[key] == row[key] else np.nan
        rows.append(row)
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    df = _add_model_deviation(df, out, grid_keys)
    return df.sort_values("run_id", kind="stable").reset_index(drop=True)


def _number(value: Any) -> float:
    """A metric from JSON: None -> NaN, "inf" / "-inf" -> +-inf."""
    if value is None:
        return math.nan
    return float(value)


def _cell(value: Any) -> Any:
    """A grid value as one CSV cell (arrays and tables as JSON text)."""
    if isinstance(value, list | dict):
        return json.dumps(value, sort_keys=True)
    return value


def _add_model_deviation(df: pd.DataFrame, out: Path, grid_keys: list[str]) -> pd.DataFrame:
    """``deviation_rms_m`` / ``deviation_max_m`` of each 6-DOF run against its kinematic twin."""
    if set(df["model"].dropna()) != {"kinematic", "jsbsim"}:
        return df
    twin_keys = ["source", "kind", "index", "encounter", "seed", *grid_keys]
    df = df.copy()
    df["deviation_rms_m"] = np.nan
    df["deviation_max_m"] = np.nan
    key = df[twin_keys].astype(str).agg("|".join, axis=1)
    kin = {k: i for k, i, m in zip(key, df.index, df["model"], strict=True) if m == "kinematic"}
    for k, i, m in zip(key, df.index, df["model"], strict=True):
        if m != "jsbsim" or k not in kin:
            continue
        try:
            a = read_table(out / "runs" / str(df.at[kin[k], "run_id"]), "states")
            b = read_table(out / "runs" / str(df.at[i, "run_id"]), "states")
        except (OSError, ValueError):
            continue
        dev = model_deviation(a, b)
        if len(dev):
            df.at[i, "deviation_rms_m"] = float(dev["rms_deviation_m"].max())
            df.at[i, "deviation_max_m"] = float(dev["max_deviation_m"].max())
    return df


def metric_columns(df: pd.DataFrame) -> list[str]:
    """Numeric metric columns of a batch summary (not labels, grid keys or geometry)."""
    grid = [c for c in df.columns if "." in c and not c.startswith("geom.")]
    skip = NOT_METRICS | set(grid)
    return [
        c
        for c in df.columns
        if c not in skip and not c.startswith("geom.") and pd.api.types.is_numeric_dtype(df[c])
    ]


def group_keys(df: pd.DataFrame) -> list[str]:
    """Columns that define a parameter setting: source, model and the grid keys."""
    grid = [c for c in df.columns if "." in c and not c.startswith("geom.")]
    return ["source", "model", *grid]


def confidence_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Two-sided Student-t interval of the mean (:func:`analysis.statistics.t_interval`)."""
    from analysis import statistics  # scipy.stats: imported by the reports, not the workers

    return statistics.t_interval(values, level)


def _group_rows(df: pd.DataFrame, keys: list[str], metrics: list[str]) -> list[dict[str, Any]]:
    from analysis import statistics

    rows = []
    for setting, g in df.groupby(keys, sort=True, dropna=False):
        setting = setting if isinstance(setting, tuple) else (setting,)
        ok = g[g["status"] == "ok"]
        for metric in metrics:
            values = ok[metric].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            est = statistics.estimate(values, metric)
            row = dict(zip(keys, setting, strict=True))
            row.update(
                {
                    "metric": metric,
                    "runs": len(g),
                    "failed": int((g["status"] != "ok").sum()),
                    "count": len(values),
                    "mean": est.mean,
                    "std": float(np.std(values, ddof=1)) if len(values) > 1 else math.nan,
                    "ci95_low": est.low,
                    "ci95_high": est.high,
                    "interval_method": est.method,
                }
            )
            rows.append(row)
    return rows


def groups(df: pd.DataFrame) -> pd.DataFrame:
    """``batch_groups.csv`` rows from a batch summary (see the module docstring)."""
    if df.empty:
        return pd.DataFrame()
    keys = group_keys(df)
    metrics = metric_columns(df)
    filled = df.copy()
    for k in keys:
        filled[k] = filled[k].astype(str)
    rows = _group_rows(filled, keys, metrics)
    if filled["source"].nunique() > 1:
        overall = filled.assign(source=ALL_SOURCES)
        rows += _group_rows(overall, keys, metrics)
    return pd.DataFrame(rows)


def compare(df: pd.DataFrame) -> pd.DataFrame:
    """``batch_compare.csv`` rows from a batch summary (see the module docstring)."""
    columns = [
        "measure", "resolver_a", "resolver_b", "setting", "n_pairs", "mean_a", "mean_b",
        "mean_difference", "ci95_low", "ci95_high", "interval_method", "test", "p_value",
        "only_a", "only_b",
    ]  # fmt: skip
    if df.empty or RESOLVER not in df:
        return pd.DataFrame(columns=columns)
    from analysis import statistics

    ok = df[df["status"] == "ok"].copy()
    others = [k for k in group_keys(df) if k not in ("source", RESOLVER)]
    pair_keys = ["source", "kind", "index", "encounter", "seed", *others]
    for k in pair_keys:
        ok[k] = ok[k].astype(str)
    ok["_pair"] = ok[pair_keys].agg("|".join, axis=1)
    ok["_setting"] = ok[others].agg("|".join, axis=1) if others else ""
    resolvers = sorted(ok[RESOLVER].astype(str).unique())
    rows = []
    for setting, g in ok.groupby("_setting", sort=True):
        by = {r: g[g[RESOLVER].astype(str) == r].set_index("_pair") for r in resolvers}
        for measure in metric_columns(df):
            for i, ra in enumerate(resolvers):
                for rb in resolvers[i + 1 :]:
                    a = by[ra][measure]
                    b = by[rb][measure]
                    joined = pd.concat([a, b], axis=1, keys=["a", "b"], join="inner")
                    joined = joined[np.isfinite(joined.to_numpy(dtype=float)).all(axis=1)]
                    if joined.empty:
                        continue
                    c = statistics.paired_compare(
                        joined["a"].to_numpy(dtype=float), joined["b"].to_numpy(dtype=float)
                    )
                    rows.append(
                        {
                            "measure": measure,
                            "resolver_a": ra,
                            "resolver_b": rb,
                            "setting": setting,
                            "n_pairs": c.n_pairs,
                            "mean_a": c.mean_a,
                            "mean_b": c.mean_b,
                            "mean_difference": c.mean_difference,
                            "ci95_low": c.low,
                            "ci95_high": c.high,
                            "interval_method": c.interval_method,
                            "test": c.test,
                            "p_value": c.p_value,
                            "only_a": c.discordant_a,
                            "only_b": c.discordant_b,
                        }
                    )
    return pd.DataFrame(rows, columns=columns)


def write_reports(out: Path, *, figures: bool = True, recompute: bool = False) -> list[Path]:
    """Write ``batch_summary.csv``, ``batch_groups.csv``, ``batch_compare.csv`` (and figures).

    ``recompute``: measure every run folder again (:func:`collect`).
    """
    df = collect(out, recompute=recompute)
    written = []
    summary_path = out / SUMMARY
    df.to_csv(summary_path, index=False)
    written.append(summary_path)
    groups_path = out / GROUPS
    groups(df).to_csv(groups_path, index=False)
    written.append(groups_path)
    compare_path = out / COMPARE
    compare(df).to_csv(compare_path, index=False)
    written.append(compare_path)
    if figures and not df.empty:
        from analysis.batch_plots import plot_batch

        written += plot_batch(df, out / "plots")
    return written
