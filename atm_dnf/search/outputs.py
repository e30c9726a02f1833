"""What a search leaves in its folder besides the history.

* ``worst_<resolver>.toml``: the worst case's resolved scenario, written by
  :func:`atm_dnf.scenario.writer.scenario_to_toml` (exact: running it again
  gives the same run bit for bit). With ``model = "both"`` it is the 6-DOF
  scenario, whose comparison (``atm-dnf compare``) reruns both models.
* ``worst_<resolver>/``: that scenario run again from the file, with plots
  (``model = "both"``: the ``kinematic/`` and ``jsbsim/`` folders of
  :func:`atm_dnf.run.comparison.run_comparison`), and its objective recomputed
  from it (``reproduced`` in the summary says it equals the recorded value).
* ``search_convergence.png``: the worst value found so far against the
  evaluations, one line per resolver.
* ``search_summary.json``: per resolver the worst case (value, parameters,
  evaluation, run ids, reproduction), the evaluations used and their statuses;
  the budget, seed, objective and optimiser settings.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.writer import scenario_to_toml
from atm_dnf.search.history import Evaluation
from atm_dnf.search.objective import OBJECTIVES, objective_value
from atm_dnf.search.optimiser import optimiser_settings
from atm_dnf.search.space import evaluation_scenarios
from atm_dnf.search.spec import SearchSpec

SUMMARY = "search_summary.json"
CONVERGENCE = "search_convergence.png"


def worst_name(resolver: str) -> str:
    """``worst_<resolver>``: the stem of the worst case's scenario file and run folder."""
    return f"worst_{resolver}"


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else str(value)
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def write_worst_case(
    spec: SearchSpec, out: Path, best: Evaluation, *, plots: bool = True
) -> dict[str, Any]:
    """Write ``worst_<resolver>.toml``, run it again into ``worst_<resolver>/``, compare.

    Returns
    -------
    dict
        ``scenario`` (file name), ``run_folder``, ``reproduced_objective`` and
        ``reproduced`` (the rerun's objective equals the recorded one exactly).
    """
    from atm_dnf.run.comparison import run_comparison
    from atm_dnf.run.execute import execute_run

    name = worst_name(best.resolver)
    scenario = evaluation_scenarios(spec, best.resolver, best.x)[-1]
    header = (
        f"{name}: the worst case atm-dnf search found for resolver {best.resolver!r}\n"
        f"search {spec.name} ({spec.path}), evaluation {best.key}: "
        f"{spec.objective} = {best.objective!r}\n"
        + ", ".join(f"{k} = {v!r}" for k, v in best.values.items())
        + "\n"
        + (
            f"atm-dnf compare {name}.toml reruns both models"
            if spec.model == "both"
            else f"atm-dnf run {name}.toml reruns it"
        )
    )
    toml_path = out / f"{name}.toml"
    tmp_toml = out / f"{name}.toml.tmp"
    tmp_toml.write_text(scenario_to_toml(scenario, header=header), encoding="utf-8")
    os.replace(tmp_toml, toml_path)
    again = load_scenario(toml_path)
    folder = out / name
    tmp = out / f".tmp-{name}"
    shutil.rmtree(tmp, ignore_errors=True)
    if spec.model == "both":
        run_comparison(again, tmp, plots=plots)
        folders = [folder / "kinematic", folder / "jsbsim"]
        tmp_folders = [tmp / "kinematic", tmp / "jsbsim"]
    else:
        execute_run(again, tmp, plots=plots)
        folders, tmp_folders = [folder], [tmp]
    value = objective_value(spec.objective, tmp_folders)
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)
    return {
        "scenario": toml_path.name,
        "run_folder": name,
        "run_folders": [str(f.relative_to(out)) for f in folders],
        "reproduced_objective": value,
        "reproduced": value == best.objective,
    }


def plot_convergence(spec: SearchSpec, rows: Sequence[Evaluation], path: Path) -> Path:
    """Worst value so far against evaluations, one line per resolver (Agg, no pyplot)."""
    objective = OBJECTIVES[spec.objective]
    fig = Figure(figsize=(6.4, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for resolver in spec.resolvers:
        mine = [r for r in rows if r.resolver == resolver]
        best, xs, ys = math.inf, [], []
        for i, row in enumerate(mine, start=1):
            if row.status == "ok" and row.score < best:
                best = row.score
            if math.isfinite(best):
                xs.append(i)
                ys.append(objective.value_of(best))
        if xs:
            ax.step(xs, ys, where="post", label=resolver)
    ax.set_xlabel("evaluations")
    worse = "lower" if objective.sense == "min" else "higher"
    ax.set_ylabel(f"worst {spec.objective} so far [{objective.unit}]")
    ax.set_title(f"{spec.name}: {spec.generator}, {spec.model} ({worse} = worse)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def write_summary(
    spec: SearchSpec,
    out: Path,
    rows: Sequence[Evaluation],
    worst: Mapping[str, Evaluation | None],
    reproductions: Mapping[str, Mapping[str, Any]],
) -> Path:
    """``search_summary.json`` (see the module docstring), written atomically."""
    objective = OBJECTIVES[spec.objective]
    resolvers: dict[str, Any] = {}
    for resolver in spec.resolvers:
        mine = [r for r in rows if r.resolver == resolver]
        best = worst.get(resolver)
        entry: dict[str, Any] = {
            "evaluations": len(mine),
            "statuses": dict(Counter(r.status for r in mine)),
            "worst": None,
        }
        if best is not None:
            entry["worst"] = {
                "objective": best.objective,
                "evaluation": mine.index(best) + 1 if best in mine else None,
                "key": best.key,
                "params": best.values,
                "point": list(best.x),
                "run_ids": list(best.run_ids),
                **reproductions.get(resolver, {}),
            }
        resolvers[resolver] = entry
    summary = {
        "name": spec.name,
        "spec": str(spec.path),
        "spec_hash": spec.content_hash,
        "generator": spec.generator,
        "model": spec.model,
        "objective": spec.objective,
        "worse_when": "lower" if objective.sense == "min" else "higher",
        "unit": objective.unit,
        "budget": spec.budget,
        "budget_used": {r: resolvers[r]["evaluations"] for r in spec.resolvers},
        "seed": spec.seed,
        "encounter_seed": spec.encounter_seed,
        "dimensions": [
            {"name": d.name, "lo": d.lo, "hi": d.hi, "choices": list(d.choices)}
            for d in spec.dimensions
        ],
        "optimiser": optimiser_settings(spec),
        "resolvers": resolvers,
    }
    path = out / SUMMARY
    tmp = out / (SUMMARY + ".tmp")
    tmp.write_text(json.dumps(_jsonable(summary), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
