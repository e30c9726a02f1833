"""Search specs (``scenarios/search/*.toml``): which encounters to search, for what, how.

A search spec is read and checked whole before anything runs; every problem
is reported at once (:class:`~atm_dnf.errors.InputError`, exit 2, one line
each). The format (``docs/contracts.md``)::

    schema_version = 1
    name = "pairwise_min_separation"
    description = "..."

    [search]
    generator = "random_pairwise"      # a kind of atm_dnf.generators.GENERATORS
    resolvers = ["dnf", "mvp", "none"] # each searched separately
    model = "kinematic"                # "kinematic" | "jsbsim" | "both"
    objective = "min_separation"       # "min_separation" | "time_to_goal" | "model_deviation"
    budget = 200                       # evaluations per resolver (--budget)
    seed = 0                           # optimiser seed (--seed)
    encounter_seed = 0                 # generator seed of every encounter

    [search.params]                    # fixed generator parameters
    world_radius_m = 20000.0

    [search.box]                       # searched: generator parameters or dotted scenario keys
    relative_bearing_deg = [0.0, 180.0]
    "surveillance.latency_s" = [0.0, 2.0]

    [search.choices]                   # searched categorically (an integer index)
    aircraft = ["737", "A320"]

    [search.set]                       # fixed dotted scenario overrides
    "simulation.physics_hz" = 100

    [search.optimiser]
    method = "differential_evolution"  # | "random" (uniform sampling, the baseline)
    population = 10                    # evaluations per generation
    strategy = "best1bin"
    mutation = [0.5, 1.0]
    recombination = 0.7

:func:`is_search_spec` tells a search spec (a top-level ``[search]`` table)
from a scenario or a study, so that ``atm-dnf validate`` can dispatch to
:func:`load_search_spec`.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from atm_dnf.batch.overrides import key_problem
from atm_dnf.errors import InputError
from atm_dnf.generators import GENERATORS, parse_generator_params
from atm_dnf.scenario.loader import read_toml
from atm_dnf.search.space import (
    generator_fields,
    generator_value,
    is_numeric_hint,
    probe_problems,
)
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import is_integer, is_number, show

TOP_KEYS = ("schema_version", "name", "description", "search")
SEARCH_KEYS = (
    "generator",
    "resolvers",
    "model",
    "objective",
    "budget",
    "seed",
    "encounter_seed",
    "params",
    "box",
    "choices",
    "set",
    "optimiser",
)
OPTIMISER_KEYS = ("method", "population", "strategy", "mutation", "recombination")
RESOLVERS = ("dnf", "mvp", "none")
MODELS = ("kinematic", "jsbsim", "both")
METHODS = ("differential_evolution", "random")
STRATEGIES = (
    "best1bin",
    "best1exp",
    "rand1bin",
    "rand1exp",
    "rand2bin",
    "rand2exp",
    "randtobest1bin",
    "randtobest1exp",
    "currenttobest1bin",
    "currenttobest1exp",
    "best2exp",
    "best2bin",
)
OBJECTIVE_MODELS: Mapping[str, tuple[str, ...]] = {
    "min_separation": ("kinematic", "jsbsim"),
    "time_to_goal": ("kinematic", "jsbsim"),
    "model_deviation": ("both",),
}
"""Objective -> the ``model`` values it accepts (the deviation needs both models)."""

GENERATOR_RANGES: Mapping[str, tuple[float, float]] = {
    "relative_bearing_deg": (0.0, 180.0),
    "heading_deg": (0.0, 360.0),
    "angle_deg": (-360.0, 360.0),
    "margin": (0.0, 1.0),
}
"""Ranges of generator parameters that the generators do not check themselves [their units]."""

FIXED_BY_SEARCH = ("model",)
"""Generator parameters that ``search.model`` sets."""


@dataclass(frozen=True)
class Dimension:
    """One searched coordinate.

    Attributes
    ----------
    name : str
        A generator parameter (``miss_horizontal_m``) or a dotted scenario key.
    lo, hi : float
        Bounds (for a categorical dimension: 0 and ``len(choices) - 1``).
    scenario_key : bool
        True for a dotted scenario key, False for a generator parameter.
    choices : tuple
        Values of a categorical dimension (empty for a numeric one); the
        optimiser searches the integer index into it.
    """

    name: str
    lo: float
    hi: float
    scenario_key: bool
    choices: tuple[Any, ...] = ()

    @property
    def integer(self) -> bool:
        """True for a categorical dimension (searched as an integer index)."""
        return bool(self.choices)

    def value(self, x: float) -> Any:
        """The parameter value of coordinate ``x`` (a choice for a categorical one)."""
        if self.choices:
            index = min(max(round(x), 0), len(self.choices) - 1)
            return self.choices[index]
        return float(x)


@dataclass(frozen=True)
class SearchSpec:
    """A validated search spec.

    Attributes
    ----------
    path : Path
    name, description : str
    generator : str
        Generator kind.
    params : mapping
        Fixed generator parameters (``model`` included, from ``search.model``).
    dimensions : tuple of Dimension
        The box, in file order (box first, then choices).
    set : mapping
        Fixed dotted scenario overrides.
    resolvers : tuple of str
    model : str
        ``kinematic``, ``jsbsim`` or ``both`` (each evaluation runs the two).
    objective : str
    budget : int
        Evaluations per resolver at most.
    seed : int
        Optimiser seed.
    encounter_seed : int
        Generator seed of every encounter.
    method, strategy : str
    population : int
        Evaluations per generation.
    mutation : tuple of 2 floats
    recombination : float
    content_hash : str
        SHA-256 (16 hex digits) of the spec's table with the effective
        budget and seed: the identity of the search for resuming.
    """

    path: Path
    name: str
    description: str
    generator: str
    params: Mapping[str, Any]
    dimensions: tuple[Dimension, ...]
    set: Mapping[str, Any]
    resolvers: tuple[str, ...]
    model: str
    objective: str
    budget: int
    seed: int
    encounter_seed: int
    method: str
    population: int
    strategy: str
    mutation: tuple[float, float]
    recombination: float
    content_hash: str

    @property
    def generator_model(self) -> str:
        """``model`` of the generator: jsbsim for ``both`` (the 6-DOF-ready encounter)."""
        return "kinematic" if self.model == "kinematic" else "jsbsim"

    @property
    def generations(self) -> int:
        """Generations (batches of ``population`` evaluations) per resolver."""
        return self.budget // self.population


def is_search_spec(data: Mapping[str, Any]) -> bool:
    """True when a TOML table is a search spec (it has a top-level ``[search]`` table)."""
    return isinstance(data.get("search"), Mapping)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables -> dotted keys (``surveillance.latency_s`` either way)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _table(data: Mapping[str, Any], key: str, problems: Problems, label: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        problems.add(label, "a table", show(value))
        return {}
    return dict(value)


def _range_problem(kind: str, name: str, hint: Any, lo: float, hi: float, params: Any) -> str:
    """Why [lo, hi] leaves the generator's range of ``name`` ('' when it does not)."""
    allowed = GENERATOR_RANGES.get(name)
    if allowed is not None and (lo < allowed[0] or hi > allowed[1]):
        return f"within [{allowed[0]:g}, {allowed[1]:g}]"
    for bound in (lo, hi):
        values = dict(params)
        values[name] = generator_value(hint, bound)
        try:
            parse_generator_params(kind, values, "")
        except InputError as err:
            mine = [p for p in err.problems if f" {name}:" in p] or err.problems
            return mine[0].split(": expected ", 1)[-1].split(", got")[0]
    return ""


def _dimensions(
    kind: str,
    box: Mapping[str, Any],
    choices: Mapping[str, Any],
    params: Mapping[str, Any],
    problems: Problems,
) -> list[Dimension]:
    hints = generator_fields(kind)
    out: list[Dimension] = []
    numeric = sorted(n for n, h in hints.items() if is_numeric_hint(h) and n not in FIXED_BY_SEARCH)
    allowed = f"a numeric parameter of {kind} ({', '.join(numeric)}) or a dotted scenario key"
    for name, value in box.items():
        key = f"search.box.{name}"
        scenario_key = "." in name
        if scenario_key:
            why = key_problem(name)
            if why is not None:
                problems.add(key, why, f'unknown key "{name}"')
                continue
        elif name not in numeric:
            problems.add(key, allowed, f'unknown parameter "{name}"')
            continue
        if name in params:
            problems.add(key, "a parameter not also fixed in search.params", "both")
            continue
        if (
            not isinstance(value, list)
            or len(value) != 2
            or not all(is_number(v) and math.isfinite(v) for v in value)
        ):
            problems.add(key, "[lo, hi] (two finite numbers)", show(value))
            continue
        lo, hi = float(value[0]), float(value[1])
        if not lo < hi:
            problems.add(key, "a non-empty box [lo, hi] with lo < hi", show(value))
            continue
        if not scenario_key:
            why = _range_problem(kind, name, hints[name], lo, hi, params)
            if why:
                problems.add(key, f"bounds inside the generator's range ({why})", show(value))
                continue
        out.append(Dimension(name, lo, hi, scenario_key))
    for name, value in choices.items():
        key = f"search.choices.{name}"
        scenario_key = "." in name
        if scenario_key:
            why = key_problem(name)
            if why is not None:
                problems.add(key, why, f'unknown key "{name}"')
                continue
        elif name not in hints or name in FIXED_BY_SEARCH:
            problems.add(key, f"a parameter of {kind} or a dotted scenario key", f'"{name}"')
            continue
        if name in params or name in box:
            problems.add(key, "a parameter searched or fixed only once", "twice")
            continue
        if not isinstance(value, list) or len(value) < 2:
            problems.add(key, "an array of at least two values", show(value))
            continue
        if not scenario_key:
            bad = []
            for choice in value:
                try:
                    parse_generator_params(kind, {**params, name: choice}, "")
                except InputError:
                    bad.append(choice)
            if bad:
                problems.add(key, f"values the generator accepts for {name}", show(bad))
                continue
        out.append(Dimension(name, 0.0, float(len(value) - 1), scenario_key, tuple(value)))
    if not out and not problems.lines:
        problems.add("search.box", "at least one searched parameter ([lo, hi])", "an empty box")
    return out


def _choice(
    table: Mapping[str, Any], key: str, choices: tuple[str, ...], default: str, p: Problems
) -> str:
    value = table.get(key, default)
    if value not in choices:
        p.add(f"search.{key}", "one of " + ", ".join(choices), show(value))
        return default
    return str(value)


def _count(
    table: Mapping[str, Any], key: str, label: str, default: int, low: int, p: Problems
) -> int:
    value = table.get(key, default)
    if not is_integer(value) or value < low:
        p.add(label, f"an integer >= {low}", show(value))
        return default
    return int(value)


def content_hash(data: Mapping[str, Any], budget: int, seed: int) -> str:
    """Identity of a search: SHA-256 of its table with the effective budget and seed."""
    table = {"spec": data, "budget": budget, "seed": seed}
    text = json.dumps(table, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def parse_search_spec(
    data: Mapping[str, Any],
    path: Path,
    *,
    budget: int | None = None,
    seed: int | None = None,
) -> SearchSpec:
    """Check a search spec's table and build the :class:`SearchSpec` (see the module docstring).

    Parameters
    ----------
    data : mapping
        The TOML table.
    path : Path
        Names the file in every problem line.
    budget, seed : int, optional
        Command-line overrides of ``search.budget`` / ``search.seed``.

    Raises
    ------
    InputError
        Every problem, one line each.
    """
    p = Problems(str(path))
    for key in data:
        if key not in TOP_KEYS:
            p.add(key, "one of " + ", ".join(TOP_KEYS), f'unknown key "{key}"')
    if data.get("schema_version", 1) != 1:
        p.add("schema_version", "1", show(data.get("schema_version")))
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        p.add("name", "a non-empty string", show(name))
        name = path.stem
    description = data.get("description", "")
    if not isinstance(description, str):
        p.add("description", "a string", show(description))
        description = ""
    search = data.get("search")
    if not isinstance(search, Mapping):
        p.add("search", "a [search] table", show(search) if search is not None else "nothing")
        raise InputError(p.lines)
    for key in search:
        if key not in SEARCH_KEYS:
            p.add(f"search.{key}", "one of " + ", ".join(SEARCH_KEYS), f'unknown key "{key}"')
    kind = search.get("generator")
    if kind not in GENERATORS:
        p.add("search.generator", "one of " + ", ".join(GENERATORS), show(kind))
        raise InputError(p.lines)
    kind = str(kind)
    resolvers = search.get("resolvers", ["dnf"])
    if (
        not isinstance(resolvers, list)
        or not resolvers
        or not all(r in RESOLVERS for r in resolvers)
        or len(set(resolvers)) != len(resolvers)
    ):
        p.add("search.resolvers", "a non-empty array of distinct dnf / mvp / none", show(resolvers))
        resolvers = ["dnf"]
    model = _choice(search, "model", MODELS, "kinematic", p)
    objective = _choice(search, "objective", tuple(OBJECTIVE_MODELS), "min_separation", p)
    if model not in OBJECTIVE_MODELS[objective]:
        wanted = " / ".join(f'"{m}"' for m in OBJECTIVE_MODELS[objective])
        p.add("search.model", f"{wanted} for objective = {objective!r}", f'"{model}"')
    optimiser = _table(search, "optimiser", p, "search.optimiser")
    for key in optimiser:
        if key not in OPTIMISER_KEYS:
            p.add(f"search.optimiser.{key}", "one of " + ", ".join(OPTIMISER_KEYS), f'"{key}"')
    method = str(optimiser.get("method", "differential_evolution"))
    if method not in METHODS:
        p.add("search.optimiser.method", "one of " + ", ".join(METHODS), show(method))
    strategy = str(optimiser.get("strategy", "best1bin"))
    if strategy not in STRATEGIES:
        p.add("search.optimiser.strategy", "one of " + ", ".join(STRATEGIES), show(strategy))
    mutation = optimiser.get("mutation", [0.5, 1.0])
    if is_number(mutation):
        mutation = [mutation, mutation]
    if (
        not isinstance(mutation, list)
        or len(mutation) != 2
        or not all(is_number(m) and 0 <= m < 2 for m in mutation)
        or mutation[0] > mutation[1]
    ):
        p.add("search.optimiser.mutation", "a number or [lo, hi] within [0, 2)", show(mutation))
        mutation = [0.5, 1.0]
    recombination = optimiser.get("recombination", 0.7)
    if not is_number(recombination) or not 0 <= recombination <= 1:
        p.add("search.optimiser.recombination", "a number in [0, 1]", show(recombination))
        recombination = 0.7
    params = _table(search, "params", p, "search.params")
    for key in FIXED_BY_SEARCH:
        if key in params:
            p.add(f"search.params.{key}", "no value (search.model sets it)", show(params[key]))
    params = {k: v for k, v in params.items() if k not in FIXED_BY_SEARCH}
    generator_model = "kinematic" if model == "kinematic" else "jsbsim"
    params["model"] = generator_model
    try:
        parse_generator_params(kind, params, str(path), "search.params.")
    except InputError as err:
        p.extend(err.problems)
    box = _flatten(_table(search, "box", p, "search.box"))
    choices = _flatten(_table(search, "choices", p, "search.choices"))
    fixed = _flatten(_table(search, "set", p, "search.set"))
    for key in fixed:
        why = key_problem(key)
        if why is not None:
            p.add(f'search.set."{key}"', why, "an unknown key")
        elif key == "planner.resolver":
            p.add(f'search.set."{key}"', "no value (search.resolvers sets it)", "a value")
    dimensions = _dimensions(kind, box, choices, params, p) if not p.lines else []
    n_dims = max(1, len(dimensions))
    population = _count(
        optimiser, "population", "search.optimiser.population", max(5, 2 * n_dims), 5, p
    )
    budget = _count(search, "budget", "search.budget", 100, 1, p) if budget is None else budget
    if budget < population:
        p.add("search.budget", f"at least the population ({population})", show(budget))
    seed = _count(search, "seed", "search.seed", 0, 0, p) if seed is None else seed
    encounter_seed = _count(search, "encounter_seed", "search.encounter_seed", 0, 0, p)
    if p.lines:
        raise InputError(p.lines)
    spec = SearchSpec(
        path=path,
        name=name,
        description=description,
        generator=kind,
        params=params,
        dimensions=tuple(dimensions),
        set=fixed,
        resolvers=tuple(resolvers),
        model=model,
        objective=objective,
        budget=budget,
        seed=seed,
        encounter_seed=encounter_seed,
        method=method,
        population=population,
        strategy=strategy,
        mutation=(float(mutation[0]), float(mutation[1])),
        recombination=float(recombination),
        content_hash=content_hash(data, budget, seed),
    )
    lines = probe_problems(spec)
    if lines:
        raise InputError(lines)
    return spec


def load_search_spec(
    path: str | Path, *, budget: int | None = None, seed: int | None = None
) -> SearchSpec:
    """Read and check a search spec file (see :func:`parse_search_spec`).

    Raises
    ------
    InputError
        Unreadable file, TOML syntax, or any problem of the spec, one line each.
    """
    path = Path(path)
    return parse_search_spec(read_toml(path), path, budget=budget, seed=seed)
