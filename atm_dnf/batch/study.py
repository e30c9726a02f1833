"""Study files: scenarios or generators x flight models x seeds x a parameter grid.

A study (``scenarios/studies/*.toml``) is read and **every** run it implies
is built and validated before anything runs; all problems are reported at
once (:class:`~atm_dnf.errors.InputError`, exit 2). The format::

    schema_version = 1
    name = "pairwise_random"
    description = "..."

    [[scenarios]]                  # scenario files, relative to the study file
    file = "../headon_2agents.toml"

    [[generators]]                 # generated encounters (atm-dnf generate)
    kind = "random_pairwise"
    count = 200
    seed = 1
    params = { t_cpa_s = [1.0, 1.6] }

    [runs]
    models = ["kinematic"]         # simulation.model of every run (default: the scenario's)
    seeds = [0]                    # simulation.seed of every run (default: the scenario's)

    [set]                          # fixed overrides, dotted scenario keys
    "simulation.physics_hz" = 200

    [grid]                         # every combination of these values
    "planner.resolver" = ["dnf", "none", "mvp"]

Each run gets a deterministic id: the first 16 hex digits of the SHA-256 of
its resolved scenario's TOML text (:func:`run_id`).
"""

from __future__ import annotations

import hashlib
import itertools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from atm_dnf.batch.overrides import apply_overrides, key_problem
from atm_dnf.errors import InputError, InputWarning
from atm_dnf.generators import GENERATORS, generate
from atm_dnf.scenario.loader import load_scenario, scenario_to_toml
from atm_dnf.scenario.model import Scenario
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import Bad, Rule, check_value, show
from atm_dnf.validation.tables import read_toml

STUDY_KEYS = (
    "schema_version",
    "name",
    "description",
    "scenarios",
    "generators",
    "runs",
    "set",
    "grid",
)
GENERATOR_KEYS = ("kind", "count", "seed", "params", "label")
SCENARIO_KEYS = ("file", "label")
RUNS_KEYS = ("models", "seeds")
MODELS = ("kinematic", "jsbsim")


@dataclass(frozen=True)
class RunSpec:
    """One run of a study.

    Attributes
    ----------
    run_id : str
        Hash of the resolved scenario (16 hex digits).
    scenario : Scenario
        The resolved, validated scenario.
    labels : mapping
        ``source`` (generator label or scenario file stem), ``kind``
        (generator kind or ``"file"``), ``index`` (encounter index),
        ``encounter`` (scenario name), ``model``, ``seed``, and the value of
        every grid key (under its dotted name).
    geometry : mapping
        Generator geometry record (empty for scenario files).
    """

    run_id: str
    scenario: Scenario
    labels: Mapping[str, Any]
    geometry: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """A validated study: its runs in a deterministic order."""

    name: str
    description: str
    path: Path
    grid_keys: tuple[str, ...]
    runs: tuple[RunSpec, ...]


def run_id(scenario: Scenario) -> str:
    """Deterministic id of a resolved scenario: SHA-256 of its TOML text, 16 hex digits."""
    return hashlib.sha256(scenario_to_toml(scenario).encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class _Source:
    scenario: Scenario
    label: str
    kind: str
    index: int
    geometry: Mapping[str, float]


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables -> dotted keys (``planner.k = 2`` and ``"planner.k" = 2`` alike)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def _unknown(
    table: Mapping[str, Any], allowed: tuple[str, ...], prefix: str, check: Problems
) -> None:
    for key in table:
        if key not in allowed:
            check.add(f"{prefix}{key}", f"one of {', '.join(allowed)}", "an unknown key")


def _checked(
    entry: Mapping[str, Any],
    key: str,
    default: object,
    hint: Any,
    rule: Rule,
    where: str,
    check: Problems,
) -> Any:
    """``entry[key]`` (or ``default``) checked against ``hint`` and ``rule``; None if bad."""
    value = entry.get(key, default)
    result = check_value(value, hint, rule)
    if isinstance(result, Bad):
        check.add(where, result.expected, result.got if result.got is not None else show(value))
        return None
    return result


_COUNT = Rule(low=1)
_SEED = Rule(low=0)


def _sources(data: Mapping[str, Any], path: Path, check: Problems) -> list[_Source]:
    """Scenario files and generated encounters, in file order."""
    out: list[_Source] = []
    scenarios = data.get("scenarios", [])
    generators = data.get("generators", [])
    if not isinstance(scenarios, list):
        check.add("scenarios", "an array of tables ([[scenarios]])", show(scenarios))
        scenarios = []
    if not isinstance(generators, list):
        check.add("generators", "an array of tables ([[generators]])", show(generators))
        generators = []
    if not scenarios and not generators:
        check.add("scenarios", "at least one [[scenarios]] or [[generators]] table", "none")
    for i, entry in enumerate(scenarios):
        key = f"scenarios[{i}]"
        if not isinstance(entry, Mapping):
            check.add(key, "a table", show(entry))
            continue
        _unknown(entry, SCENARIO_KEYS, key + ".", check)
        file = entry.get("file")
        if not isinstance(file, str) or not file:
            check.add(key + ".file", "a scenario file path (relative to the study)", show(file))
            continue
        scenario_path = (path.parent / file).resolve()
        if not scenario_path.is_file():
            check.add(
                key + ".file",
                "an existing scenario file",
                f"{file} (no such file: {scenario_path})",
            )
            continue
        try:
            scenario = load_scenario(scenario_path)
        except InputError as err:
            check.extend(err.problems)
            continue
        label = entry.get("label", scenario_path.stem)
        out.append(_Source(scenario, str(label), "file", 0, {}))
    for i, entry in enumerate(generators):
        key = f"generators[{i}]"
        if not isinstance(entry, Mapping):
            check.add(key, "a table", show(entry))
            continue
        _unknown(entry, GENERATOR_KEYS, key + ".", check)
        kinds = Rule(choices=tuple(GENERATORS))
        kind = _checked(entry, "kind", None, str, kinds, key + ".kind", check)
        count = _checked(entry, "count", 1, int, _COUNT, key + ".count", check)
        seed = _checked(entry, "seed", 0, int, _SEED, key + ".seed", check)
        params = entry.get("params", {})
        if not isinstance(params, Mapping):
            check.add(key + ".params", "a table of generator parameters", show(params))
            continue
        if kind is None or count is None or seed is None:
            continue
        try:
            encounters = generate(kind, count, seed, dict(params), str(path), f"{key}.params.")
        except InputError as err:
            check.extend(err.problems)
            continue
        label = str(entry.get("label", kind))
        for enc in encounters:
            out.append(_Source(enc.scenario, label, enc.kind, enc.index, enc.geometry))
    return out


def _runs_table(
    data: Mapping[str, Any], check: Problems
) -> tuple[list[str | None], list[int | None]]:
    runs = data.get("runs", {})
    if not isinstance(runs, Mapping):
        check.add("runs", "a table", show(runs))
        return [None], [None]
    _unknown(runs, RUNS_KEYS, "runs.", check)
    models: list[str | None] = [None]
    seeds: list[int | None] = [None]
    if "models" in runs:
        value = runs["models"]
        if not isinstance(value, list) or not value or not all(v in MODELS for v in value):
            check.add("runs.models", 'a non-empty array of "kinematic" / "jsbsim"', show(value))
        else:
            models = list(dict.fromkeys(value))
    if "seeds" in runs:
        value = runs["seeds"]
        if (
            not isinstance(value, list)
            or not value
            or not all(not isinstance(check_value(v, int, _SEED), Bad) for v in value)
        ):
            check.add("runs.seeds", "a non-empty array of integers >= 0", show(value))
        else:
            seeds = list(dict.fromkeys(value))
    return models, seeds


def _overrides(data: Mapping[str, Any], name: str, check: Problems, grid: bool) -> dict[str, Any]:
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        check.add(name, "a table of dotted scenario keys", show(table))
        return {}
    out = {}
    for key, value in _flatten(table).items():
        why = key_problem(key)
        if why is not None:
            check.add(f'{name}."{key}"', why, "an unknown key")
            continue
        if grid and (not isinstance(value, list) or not value):
            check.add(f'{name}."{key}"', "a non-empty array of values", show(value))
            continue
        out[key] = value
    return out


def _prefixed(lines: list[str], source: str, keys: Mapping[str, str]) -> list[str]:
    """Loader lines ``SOURCE: key: ...`` -> ``SOURCE: grid."key": ...`` for study keys."""
    out = []
    for line in lines:
        for key, table in keys.items():
            head = f"{source}: {key}:"
            if line.startswith(head):
                line = f'{source}: {table}."{key}":' + line[len(head) :]
                break
        out.append(line)
    return out


def load_study(path: str | Path) -> Study:
    """Read a study file and build and validate every run.

    Raises
    ------
    InputError
        Every problem (study keys, scenario files, generator parameters,
        grid keys and values), one line each, before anything runs.
    """
    path = Path(path)
    data = read_toml(path)
    check = Problems(str(path))
    _unknown(data, STUDY_KEYS, "", check)
    version = data.get("schema_version", 1)
    if version != 1:
        check.add("schema_version", "1", show(version))
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        check.add("name", "a non-empty string", show(name))
        name = path.stem
    description = data.get("description", "")
    if not isinstance(description, str):
        check.add("description", "a string", show(description))
        description = ""
    sources = _sources(data, path, check)
    models, seeds = _runs_table(data, check)
    fixed = _overrides(data, "set", check, grid=False)
    grid = _overrides(data, "grid", check, grid=True)
    check.raise_if_any()
    grid_keys = tuple(grid)
    combos = list(itertools.product(*(grid[k] for k in grid_keys)))
    study_keys = {k: "set" for k in fixed} | {k: "grid" for k in grid_keys}
    runs: list[RunSpec] = []
    seen: set[str] = set()
    run_warnings: list[set[str]] = []  # the ignored-setting warnings of each run
    for source in sources:
        for model, seed in itertools.product(models, seeds):
            for combo in combos:
                overrides = dict(fixed)
                if model is not None:
                    overrides["simulation.model"] = model
                if seed is not None:
                    overrides["simulation.seed"] = seed
                overrides.update(zip(grid_keys, combo, strict=True))
                try:
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always", InputWarning)
                        scenario = apply_overrides(source.scenario, overrides, str(path))
                except InputError as err:
                    check.extend(_prefixed(err.problems, str(path), study_keys))
                    continue
                run_warnings.append({str(w.message) for w in caught})
                ident = run_id(scenario)
                if ident in seen:
                    continue  # the same resolved scenario twice: run it once
                seen.add(ident)
                labels: dict[str, Any] = {
                    "source": source.label,
                    "kind": source.kind,
                    "index": source.index,
                    "encounter": source.scenario.name,
                    "model": scenario.simulation.model,
                    "seed": scenario.simulation.seed,
                }
                labels.update(zip(grid_keys, combo, strict=True))
                runs.append(RunSpec(ident, scenario, labels, dict(source.geometry)))
    check.raise_if_any()
    _warn_settings_no_run_reads(run_warnings)
    return Study(name, description, path, grid_keys, tuple(runs))


def _warn_settings_no_run_reads(run_warnings: list[set[str]]) -> None:
    """Warn about a setting only if every run of the study ignores it.

    A study crosses kinds on purpose: ``planner.k`` set for a grid of resolvers
    is read by the DNF runs and ignored by the baselines, and that is the
    like-for-like comparison, not a mistake.
    """
    if not run_warnings:
        return
    for line in sorted(set.intersection(*run_warnings)):
        warnings.warn(line, InputWarning, stacklevel=3)
