"""The optimiser of a search: seeded differential evolution, or uniform sampling as a baseline.

``method = "differential_evolution"`` runs
:func:`scipy.optimize.differential_evolution` with ``updating="deferred"``
and a ``workers`` callable (:class:`PopulationMap`): scipy hands it every
population (the initial one, then each generation's trial points) at once,
which is the documented way to evaluate a population in parallel; here the
population becomes one batch on the study engine. The initial population is a
seeded Latin hypercube of ``population`` points (:func:`initial_population`),
``maxiter = budget // population - 1``, no polishing (it would spend
evaluations outside the budget), ``tol = atol = 0`` (stop early only when every
member scores the same). Categorical dimensions are integer indices
(``integrality``). ``method = "random"`` evaluates ``budget // population``
batches of points drawn uniformly from the box with
``numpy.random.default_rng(seed)``.

Each resolver is searched separately with the same seed (so every resolver
starts from the same population).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from atm_dnf.search.evaluate import Evaluator
from atm_dnf.search.spec import SearchSpec


def _bounds(spec: SearchSpec) -> list[tuple[float, float]]:
    return [(d.lo, d.hi) for d in spec.dimensions]


def initial_population(spec: SearchSpec) -> np.ndarray:
    """Seeded Latin hypercube of ``population`` points in the box, shape (population, D)."""
    dims = spec.dimensions
    unit = qmc.LatinHypercube(d=len(dims), rng=np.random.default_rng(spec.seed)).random(
        spec.population
    )
    points = np.empty_like(unit)
    for j, d in enumerate(dims):
        if d.integer:
            points[:, j] = np.minimum(np.floor(unit[:, j] * (d.hi + 1.0)), d.hi)
        else:
            points[:, j] = d.lo + unit[:, j] * (d.hi - d.lo)
    return points


def uniform_points(spec: SearchSpec, rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` points drawn uniformly from the box (categorical: uniform index), (count, D)."""
    points = np.empty((count, len(spec.dimensions)))
    for i in range(count):
        for j, d in enumerate(spec.dimensions):
            if d.integer:
                points[i, j] = float(rng.integers(0, int(d.hi) + 1))
            else:
                points[i, j] = rng.uniform(d.lo, d.hi)
    return points


class PopulationMap:
    """The ``workers`` callable of differential evolution: one population, one engine batch.

    scipy calls ``workers(func, population)`` with its wrapped objective;
    every point is evaluated by :meth:`Evaluator.evaluate` instead (``func``
    is :func:`not_called`), returning the scores in order.
    """

    def __init__(self, evaluator: Evaluator, resolver: str) -> None:
        self.evaluator = evaluator
        self.resolver = resolver
        self.generation = 0

    def __call__(self, func: Callable[..., Any], population: Iterable[Any]) -> list[float]:
        rows = self.evaluator.evaluate(self.resolver, self.generation, list(population))
        self.generation += 1
        return [row.score for row in rows]


def not_called(x: Sequence[float]) -> float:
    """The objective handed to scipy; never called (the ``workers`` map evaluates batches)."""
    raise RuntimeError("the search evaluates whole populations through PopulationMap")


def optimiser_settings(spec: SearchSpec) -> dict[str, Any]:
    """The settings recorded in ``search_summary.json``."""
    if spec.method == "random":
        return {
            "method": "random",
            "population": spec.population,
            "generations": spec.generations,
            "rng": "numpy.random.default_rng(seed)",
        }
    return {
        "method": "scipy.optimize.differential_evolution",
        "population": spec.population,
        "generations": spec.generations,
        "maxiter": spec.generations - 1,
        "strategy": spec.strategy,
        "mutation": list(spec.mutation),
        "recombination": spec.recombination,
        "init": "latin hypercube (scipy.stats.qmc, seeded)",
        "updating": "deferred",
        "polish": False,
        "tol": 0.0,
        "atol": 0.0,
        "integrality": [d.integer for d in spec.dimensions],
    }


def search_resolver(spec: SearchSpec, resolver: str, evaluator: Evaluator) -> None:
    """Search the box for ``resolver`` (its evaluations go to ``evaluator``'s history)."""
    if spec.method == "random":
        rng = np.random.default_rng(spec.seed)
        for generation in range(spec.generations):
            points = uniform_points(spec, rng, spec.population)
            evaluator.evaluate(resolver, generation, points.tolist())
        return
    differential_evolution(
        not_called,
        _bounds(spec),
        strategy=spec.strategy,
        maxiter=spec.generations - 1,
        popsize=1,
        tol=0.0,
        atol=0.0,
        mutation=spec.mutation,
        recombination=spec.recombination,
        rng=np.random.default_rng(spec.seed),
        polish=False,
        init=initial_population(spec),
        updating="deferred",
        workers=PopulationMap(evaluator, resolver),
        integrality=[d.integer for d in spec.dimensions],
    )
