"""Seeded encounter generators: parameters in, ordinary scenarios out.

Each kind in :data:`GENERATORS` turns ``(seed, index, parameters)`` into one
:class:`Encounter`: a :class:`~atm_dnf.scenario.model.Scenario` plus a record
of its geometry (the drawn or fixed quantities, for the batch reports).
Encounter ``index`` of seed ``s`` uses ``np.random.default_rng([s, index])``,
so it does not depend on how many encounters are generated.

Used by ``atm-dnf generate`` (files) and by the batch runner (in memory).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from atm_dnf.errors import InputError
from atm_dnf.generators.common import CommonParams, GeometryError, Leg, build_scenario
from atm_dnf.generators.multi import FlowParams, RingParams, converging_flows, ring, sphere
from atm_dnf.generators.pairwise import PairParams, RandomPairParams, fixed_pair, random_pair
from atm_dnf.generators.params import parse_params
from atm_dnf.scenario.model import Scenario
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import Bad, Rule, check_value, show

__all__ = [
    "GENERATORS",
    "CommonParams",
    "Encounter",
    "GeneratorKind",
    "GeometryError",
    "generate",
    "parse_generator_params",
]

LegMaker = Callable[[np.random.Generator, Any, CommonParams], tuple[list[Leg], dict[str, float]]]


@dataclass(frozen=True)
class GeneratorKind:
    """One encounter generator.

    Attributes
    ----------
    name : str
        Kind name used on the command line and in study files.
    params_type : type
        Dataclass of the kind's own parameters.
    make : callable
        ``make(rng, params, common) -> (legs, geometry)``.
    description : str
        One sentence for ``--help`` and the scenario description.
    """

    name: str
    params_type: type
    make: LegMaker
    description: str


@dataclass(frozen=True)
class Encounter:
    """A generated scenario and the geometry it was built from."""

    scenario: Scenario
    geometry: Mapping[str, float]
    kind: str
    index: int
    seed: int


def _fixed(kind: str) -> LegMaker:
    def make(
        rng: np.random.Generator, params: Any, common: CommonParams
    ) -> tuple[list[Leg], dict[str, float]]:
        return fixed_pair(kind, rng, params, common)

    return make


GENERATORS: Mapping[str, GeneratorKind] = MappingProxyType(
    {
        "head_on": GeneratorKind(
            "head_on", PairParams, _fixed("head_on"), "Two aircraft on reciprocal tracks."
        ),
        "crossing": GeneratorKind(
            "crossing", PairParams, _fixed("crossing"), "Two aircraft crossing at angle_deg."
        ),
        "overtaking": GeneratorKind(
            "overtaking",
            PairParams,
            _fixed("overtaking"),
            "A faster aircraft catching up with a slower one on the same track.",
        ),
        "vertical": GeneratorKind(
            "vertical",
            PairParams,
            _fixed("vertical"),
            "A level aircraft and one climbing or descending through its level.",
        ),
        "random_pairwise": GeneratorKind(
            "random_pairwise",
            RandomPairParams,
            random_pair,
            "Two aircraft with bearing, closing speed, vertical rates, time to CPA and miss "
            "distance drawn from ranges.",
        ),
        "converging_flows": GeneratorKind(
            "converging_flows",
            FlowParams,
            converging_flows,
            "In-trail streams converging on the workspace centre.",
        ),
        "ring": GeneratorKind(
            "ring",
            RingParams,
            ring,
            "N aircraft on a horizontal ring bound for near-antipodal goals.",
        ),
        "sphere": GeneratorKind(
            "sphere", RingParams, sphere, "N aircraft on a sphere bound for near-antipodal goals."
        ),
    }
)


def parse_generator_params(
    kind: str, values: Mapping[str, Any], source: str, prefix: str = ""
) -> tuple[CommonParams, Any]:
    """Split and check user parameters of ``kind`` into (common, kind-specific).

    Raises
    ------
    InputError
        Unknown kind, unknown key or bad value (every problem at once).
    """
    problems = Problems(source)
    if kind not in GENERATORS:
        problems.add("kind", "one of " + ", ".join(GENERATORS), show(kind))
        problems.raise_if_any()
    spec = GENERATORS[kind]
    common_names = {f.name for f in fields(CommonParams)}
    own_names = {f.name for f in fields(spec.params_type)}
    for key in values:
        if key not in common_names | own_names:
            known = ", ".join(sorted(common_names | own_names))
            problems.add(prefix + key, f"one of {known}", f'unknown key "{key}"')
    common: CommonParams | None = None
    own: Any = None
    try:
        common = parse_params(
            CommonParams, {k: v for k, v in values.items() if k in common_names}, source, prefix
        )
    except InputError as err:
        problems.extend(err.problems)
    try:
        own = parse_params(
            spec.params_type, {k: v for k, v in values.items() if k in own_names}, source, prefix
        )
    except InputError as err:
        problems.extend(err.problems)
    problems.raise_if_any()
    return common, own  # type: ignore[return-value]


def generate_one(kind: str, seed: int, index: int, common: CommonParams, params: Any) -> Encounter:
    """Encounter ``index`` of ``kind`` for ``seed``.

    Raises
    ------
    GeometryError
        If the parameters admit no encounter that fits the workspace.
    """
    spec = GENERATORS[kind]
    rng = np.random.default_rng([int(seed), int(index)])
    legs, geometry = spec.make(rng, params, common)
    scenario = build_scenario(kind, index, seed, legs, common, geometry, spec.description)
    return Encounter(scenario, MappingProxyType(dict(geometry)), kind, index, seed)


def generate(
    kind: str,
    count: int,
    seed: int,
    values: Mapping[str, Any],
    source: str = "atm-dnf generate",
    prefix: str = "",
) -> list[Encounter]:
    """``count`` encounters of ``kind`` (indices 0 .. count-1) for ``seed``.

    Raises
    ------
    InputError
        Bad parameters, or a geometry that does not fit (one line per problem).
    """
    problems = Problems(source)
    for name, value, rule in (("count", count, Rule(low=1)), ("seed", seed, Rule(low=0))):
        checked = check_value(value, int, rule)
        if isinstance(checked, Bad):
            problems.add(prefix + name, checked.expected, show(value))
    problems.raise_if_any()
    common, params = parse_generator_params(kind, values, source, prefix)
    out = []
    for index in range(count):
        try:
            out.append(generate_one(kind, seed, index, common, params))
        except GeometryError as err:
            fits = f"a geometry that fits ({kind} encounter {index})"
            problems.add(f"{prefix}params", fits, str(err))
            problems.raise_if_any()
    return out
