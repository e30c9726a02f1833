"""What a search looks for: the objective value of an evaluation's run folder(s).

Objectives (``search.objective``), each with the sense in which it is *worse*:

* ``min_separation`` (minimised): the smallest closest approach over every
  pair divided by the pair's clearance ``r_a + r_b``; the closest approach is
  :func:`analysis.metrics.pair_metrics`' ``closest_approach_m`` (over log
  samples *and* the straight segments between them, so it does not depend on
  where the log samples fall). 1 = touching the clearance, 0 = collision.
* ``time_to_goal`` (maximised): the time at which the last aircraft reaches
  its goal [s] (:func:`reach_time_s`). A run in which some aircraft never
  reaches its goal counts as :data:`NEVER_REACHED_FACTOR` x ``duration_s``:
  worse than any run that reaches, finite for the optimiser.
* ``model_deviation`` (maximised): the largest 3D distance between the
  kinematic and the 6-DOF run of the same encounter over the common log
  times, over every aircraft [m] (:func:`analysis.metrics.model_deviation`).

The optimiser minimises a *score*: the value (minimised objectives) or minus
the value (maximised ones). An evaluation that gives no value (no encounter
fits the point, or the run failed while simulating) scores
:data:`PENALTY_SCORE`, so the optimiser moves away from it; the history
records its status.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from analysis.metrics import model_deviation, pair_metrics, trajectories_from_states
from atm_dnf.run.reader import RunFolder, read_run_folder, read_table

NEVER_REACHED_FACTOR = 2.0
"""A run that never reaches its goal counts as this many times its duration [-]."""

PENALTY_SCORE = 1.0e9
"""Score of an evaluation without a value (infeasible point, failed run) [-]."""


@dataclass(frozen=True)
class Objective:
    """One objective.

    Attributes
    ----------
    name : str
    sense : str
        ``"min"`` or ``"max"``: the direction in which the value gets worse.
    metric : str
        Key of :func:`run_metrics` that holds the value of a one-model run
        (empty for the two-model deviation).
    unit : str
    """

    name: str
    sense: str
    metric: str
    unit: str

    def score(self, value: float) -> float:
        """The minimised score of a value (:data:`PENALTY_SCORE` for NaN)."""
        if not math.isfinite(value):
            return PENALTY_SCORE
        return value if self.sense == "min" else -value

    def value_of(self, score: float) -> float:
        """The value of a score (NaN for the penalty)."""
        if score >= PENALTY_SCORE:
            return math.nan
        return score if self.sense == "min" else -score


OBJECTIVES: Mapping[str, Objective] = {
    "min_separation": Objective("min_separation", "min", "min_separation_ratio", "clearances"),
    "time_to_goal": Objective("time_to_goal", "max", "reach_time_s", "s"),
    "model_deviation": Objective("model_deviation", "max", "", "m"),
}


def reach_time_s(summary: pd.DataFrame, duration_s: float) -> float:
    """Time at which the last aircraft reaches its goal [s]; never reached = penalty.

    Computed from ``summary.csv``'s ``reached_goal`` and ``reach_time_s`` (position
    within its tolerance and staying there; the heading need not have settled).

    Parameters
    ----------
    summary : DataFrame
        One row per aircraft.
    duration_s : float
        The scenario's ``simulation.duration_s``.

    Returns
    -------
    float
        ``max(reach_time_s)`` if every aircraft reached its goal, else
        ``NEVER_REACHED_FACTOR * duration_s``.
    """
    if len(summary) == 0 or "reached_goal" not in summary:
        return NEVER_REACHED_FACTOR * duration_s
    reached = summary["reached_goal"].astype(str).str.lower().isin(["true", "1"])
    times = pd.to_numeric(summary["reach_time_s"], errors="coerce")
    if not bool(reached.all()) or bool(times.isna().any()):
        return NEVER_REACHED_FACTOR * duration_s
    return float(times.max())


def min_separation_ratio(states: pd.DataFrame, radius_m: Mapping[str, float]) -> float:
    """Smallest closest approach over clearance over every pair [-] (inf with one aircraft).

    Parameters
    ----------
    states : DataFrame
        ``states.csv`` of a run.
    radius_m : mapping
        Agent id -> protected radius [m].
    """
    pairs = pair_metrics(trajectories_from_states(states, list(radius_m)), radius_m, ())
    if len(pairs) == 0:
        return math.inf
    ratio = pairs["closest_approach_m"] / pairs["clearance_m"]
    return float(ratio.min()) if ratio.notna().any() else math.nan


def run_metrics(folder: Path | RunFolder) -> dict[str, float]:
    """The one-model objectives of a run folder (the batch worker's post-processing step).

    Returns
    -------
    dict
        ``min_separation_ratio`` [clearances] and ``reach_time_s`` [s].
    """
    run = folder if isinstance(folder, RunFolder) else read_run_folder(folder)
    duration = float(run.scenario_table().get("simulation", {}).get("duration_s", math.nan))
    return {
        "min_separation_ratio": min_separation_ratio(run.states, run.radii_m()),
        "reach_time_s": reach_time_s(run.summary, duration),
    }


def max_model_deviation_m(kinematic: Path, jsbsim: Path) -> float:
    """Largest 3D distance between the two runs of one encounter over every aircraft [m]."""
    dev = model_deviation(read_table(kinematic, "states"), read_table(jsbsim, "states"))
    return float(dev["max_deviation_m"].max()) if len(dev) else math.nan


def objective_value(objective: str, folders: Sequence[Path]) -> float:
    """The objective of an evaluation's run folder(s): one, or (kinematic, jsbsim).

    This is the value ``search_history.csv`` reports, and what running the
    worst case's scenario again gives.
    """
    spec = OBJECTIVES[objective]
    if spec.metric:
        return run_metrics(folders[0])[spec.metric]
    return max_model_deviation_m(folders[0], folders[1])
