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
* ``batch_groups.csv``: per parameter setting (``source, model`` and the
  grid keys) and per metric: ``runs`` (in the setting), ``failed``,
  ``count`` (finite values over ok runs), ``mean``, ``std`` (ddof 1) and the
  95 % confidence interval of the mean, ``mean -/+ t(0.975, n-1) std /
  sqrt(n)`` (scipy.stats.t), NaN for fewer than two values.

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
from scipy import stats

from analysis.metrics import MINIMA, model_deviation, run_metrics
from atm_dnf.run.reader import is_complete, read_batch_record, read_run_folder, read_table

SUMMARY = "batch_summary.csv"
GROUPS = "batch_groups.csv"
LABELS = ("source", "kind", "index", "encounter", "model", "seed")
NOT_METRICS = {"run_id", "status", "reason", "wall_time_s", *LABELS}


def folder_metrics(folder: Path) -> dict[str, float]:
    """Metrics of one run folder (the batch worker's post-processing step)."""
    run = read_run_folder(folder)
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


def collect(out: Path) -> pd.DataFrame:
    """One row per finished run of the batch in ``out`` (see the module docstring)."""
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
        metrics = record.get("metrics") or {}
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
    """Two-sided Student-t interval of the mean of ``values`` (NaN for fewer than 2).

    :func:`scipy.stats.t.interval` with ``n - 1`` degrees of freedom around the
    sample mean, scaled by the standard error ``s / sqrt(n)``.
    """
    n = len(values)
    if n < 2:
        return math.nan, math.nan
    sem = float(stats.sem(values))
    if sem == 0.0:  # every value equal: the interval is the value itself
        mean = float(np.mean(values))
        return mean, mean
    lo, hi = stats.t.interval(level, n - 1, loc=float(np.mean(values)), scale=sem)
    return float(lo), float(hi)


def groups(df: pd.DataFrame) -> pd.DataFrame:
    """``batch_groups.csv`` rows from a batch summary (see the module docstring)."""
    if df.empty:
        return pd.DataFrame()
    keys = group_keys(df)
    metrics = metric_columns(df)
    rows = []
    filled = df.copy()
    for k in keys:
        filled[k] = filled[k].astype(str)
    for setting, g in filled.groupby(keys, sort=True, dropna=False):
        setting = setting if isinstance(setting, tuple) else (setting,)
        ok = g[g["status"] == "ok"]
        for metric in metrics:
            values = ok[metric].to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            lo, hi = confidence_interval(values)
            row = dict(zip(keys, setting, strict=True))
            row.update(
                {
                    "metric": metric,
                    "runs": len(g),
                    "failed": int((g["status"] != "ok").sum()),
                    "count": len(values),
                    "mean": float(np.mean(values)) if len(values) else math.nan,
                    "std": float(np.std(values, ddof=1)) if len(values) > 1 else math.nan,
                    "ci95_low": lo,
                    "ci95_high": hi,
                }
            )
            rows.append(row)
    return pd.DataFrame(rows)


def write_reports(out: Path, *, figures: bool = True) -> list[Path]:
    """Write ``batch_summary.csv``, ``batch_groups.csv`` (and figures) into ``out``."""
    df = collect(out)
    written = []
    summary_path = out / SUMMARY
    df.to_csv(summary_path, index=False)
    written.append(summary_path)
    groups_path = out / GROUPS
    groups(df).to_csv(groups_path, index=False)
    written.append(groups_path)
    if figures and not df.empty:
        from analysis.batch_plots import plot_batch

        written += plot_batch(df, out / "plots")
    return written
