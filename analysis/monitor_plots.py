"""The monitors figure of one run folder: where the Lyapunov argument applies, and livelocks.

``plots/monitors.png``, from the files only (:mod:`atm_dnf.run.reader`):

* top: V of eq. (6) over time (``states.csv``'s ``lyapunov``, log scale), with
  the log samples where some speed guard clipped u shaded and the log samples
  where some agent crossed its goal plane (sgn(p_i) flipped since the previous
  sample) marked;
* bottom: every agent's distance to its goal, with the start of each
  ``livelock`` event of ``events.csv`` marked.

The figure shows the log rate; ``monitors.csv`` holds the planner-rate numbers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from atm_dnf.run.reader import RunFolder, read_run_folder


def _goal_direction(agent: Any) -> np.ndarray:
    """J(goal elevation, goal azimuth), shape (3,), from a resolved ``[[agents]]`` table."""
    el, az = (float(v) for v in agent.get("goal_attitude_rad", (0.0, 0.0)))
    return np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), -np.sin(el)])


def monitor_series(run: RunFolder) -> dict[str, np.ndarray]:
    """Log-rate series of the figure: ``t_s`` (T,), ``lyapunov`` (T,), ``guard`` (T,) bool,
    ``crossing`` (T,) bool, ``goal_distance_m`` (T, N), and ``agents`` (N,)."""
    states = run.states
    agents = run.agent_tables()
    ids = [str(a["id"]) for a in agents]
    t = np.unique(states["t_s"].to_numpy(dtype=float))
    by = states.set_index(["t_s", "agent"]).sort_index()
    n_t, n = len(t), len(ids)
    full = by.reindex([(tk, a) for tk in t for a in ids])

    def col(name: str) -> np.ndarray:
        if name not in full:
            return np.zeros((n_t, n))
        return full[name].to_numpy(dtype=float, na_value=0.0).reshape(n_t, n)

    pos = np.stack([col("x_m"), col("y_m"), col("z_m")], axis=-1)
    goal = np.array([a["goal_m"] for a in agents], dtype=float).reshape(n, 3)
    direction = np.array([_goal_direction(a) for a in agents]).reshape(n, 3)
    p_sign = np.einsum("tnc,nc->tn", pos - goal[None], direction) >= 0.0
    crossing = np.zeros(n_t, dtype=bool)
    crossing[1:] = np.any(p_sign[1:] != p_sign[:-1], axis=1)
    return {
        "t_s": t,
        "lyapunov": col("lyapunov")[:, 0] if n else np.zeros(n_t),
        "guard": np.any(col("guard_active") > 0.5, axis=1),
        "crossing": crossing,
        "goal_distance_m": np.linalg.norm(pos - goal[None], axis=-1),
        "agents": np.array(ids, dtype=object),
    }


def plot_monitors(folder: str | Path, path: str | Path | None = None) -> Path:
    """Write the monitors figure of a run folder (default ``plots/monitors.png``); its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = read_run_folder(folder)
    s = monitor_series(run)
    out = Path(path) if path is not None else run.path / "plots" / "monitors.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    t, v = s["t_s"], s["lyapunov"]
    positive = v > 0
    top.semilogy(t[positive], v[positive], color="black", lw=1.0, label="V (eq. 6)")
    top.fill_between(
        t, 0, 1, where=s["guard"], transform=top.get_xaxis_transform(),
        color="tab:red", alpha=0.25, label="speed guard active",
    )  # fmt: skip
    cross_t = t[s["crossing"]]
    top.plot(
        cross_t, np.full(len(cross_t), np.nanmin(v[positive]) if positive.any() else 1.0),
        "|", color="tab:blue", ms=8, label="goal-plane crossing",
    )  # fmt: skip
    top.set_ylabel("V")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(f"{run.name}: where the Lyapunov argument applies (log rate)")
    for i, agent in enumerate(s["agents"]):
        bottom.plot(t, s["goal_distance_m"][:, i], lw=1.0, label=str(agent))
    events = run.events
    if "kind" in events:
        for _, ev in events[events["kind"] == "livelock"].iterrows():
            bottom.axvline(float(ev["t_s"]), color="tab:red", ls="--", lw=1.0)
            bottom.annotate(
                f"livelock {ev['agent']}", (float(ev["t_s"]), 0.95),
                xycoords=("data", "axes fraction"), fontsize=8, color="tab:red",
            )  # fmt: skip
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel("distance to goal [m]")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
