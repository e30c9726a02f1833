"""Figures of a batch, drawn from its summary table (``batch_summary.csv``).

* ``los_rate_vs_latency.png`` (when ``surveillance.latency_s`` varies): the
  fraction of runs with a loss of the DNF clearance against latency, one
  line per resolver (and model), with 95 % Wilson intervals.
* ``min_separation.png``: distribution of each run's minimum separation
  over the clearance, per resolver (and model); 1 = touching the clearance.
* ``kin_vs_6dof_deviation.png`` (when both models ran): RMS position
  deviation of 6-DOF runs from their kinematic twins, by encounter kind.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

RESOLVER = "planner.resolver"
LATENCY = "surveillance.latency_s"


def _series_key(df: pd.DataFrame) -> pd.Series:
    """Label of each run's line: resolver (default dnf) and, if several, model."""
    resolver = df[RESOLVER].astype(str) if RESOLVER in df else pd.Series("dnf", index=df.index)
    if df["model"].nunique() > 1:
        return resolver + " / " + df["model"].astype(str)
    return resolver


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def plot_los_vs_latency(df: pd.DataFrame, path: Path) -> Path | None:
    """LoS rate against latency (None when latency does not vary)."""
    if LATENCY not in df or df[LATENCY].nunique() < 2 or "los_dnf_any" not in df:
        return None
    ok = df[df["status"] == "ok"].copy()
    ok["series"] = _series_key(ok)
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for name, g in ok.groupby("series", sort=True):
        xs, ys, lo, hi = [], [], [], []
        for latency, h in g.groupby(LATENCY, sort=True):
            n = int(h["los_dnf_any"].notna().sum())
            k = int(h["los_dnf_any"].sum())
            a, b = wilson_interval(k, n)
            xs.append(float(str(latency)))
            ys.append(k / n if n else math.nan)
            lo.append(a)
            hi.append(b)
        y = np.array(ys)
        ax.errorbar(xs, y, yerr=[y - np.array(lo), np.array(hi) - y], marker="o", capsize=3,
                    label=str(name))  # fmt: skip
    ax.set_xlabel("surveillance latency [s]")
    ax.set_ylabel("runs with a loss of clearance [-]")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_min_separation(df: pd.DataFrame, path: Path) -> Path | None:
    """Histogram of minimum separation / clearance per resolver."""
    if "min_separation_norm" not in df:
        return None
    ok = df[(df["status"] == "ok") & np.isfinite(df["min_separation_norm"])].copy()
    if ok.empty:
        return None
    ok["series"] = _series_key(ok)
    hi = float(np.nanpercentile(ok["min_separation_norm"], 99)) * 1.05
    bins = np.linspace(0.0, max(hi, 1.2), 40)
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for name, g in ok.groupby("series", sort=True):
        ax.hist(g["min_separation_norm"], bins=bins.tolist(), histtype="step", linewidth=1.5,
                label=f"{name} (n={len(g)})")  # fmt: skip
    ax.axvline(1.0, color="k", linestyle="--", linewidth=1, label="clearance r_a + r_b")
    ax.set_xlabel("minimum separation / clearance [-]")
    ax.set_ylabel("runs")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_model_deviation(df: pd.DataFrame, path: Path) -> Path | None:
    """Box plot of 6-DOF vs kinematic RMS deviation by encounter kind."""
    if "deviation_rms_m" not in df or not np.isfinite(df["deviation_rms_m"]).any():
        return None
    dev = df[np.isfinite(df["deviation_rms_m"])]
    kinds = sorted(dev["kind"].astype(str).unique())
    data = [dev.loc[dev["kind"].astype(str) == k, "deviation_rms_m"].to_numpy() for k in kinds]
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.boxplot(data, tick_labels=kinds)
    ax.set_xlabel("encounter kind")
    ax.set_ylabel("RMS position deviation, 6-DOF vs kinematic [m]")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_batch(df: pd.DataFrame, folder: Path) -> list[Path]:
    """Draw every figure that the batch's data supports; return the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    out = [
        plot_los_vs_latency(df, folder / "los_rate_vs_latency.png"),
        plot_min_separation(df, folder / "min_separation.png"),
        plot_model_deviation(df, folder / "kin_vs_6dof_deviation.png"),
    ]
    return [p for p in out if p is not None]
