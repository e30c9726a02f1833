"""From a point of the search box to the scenario(s) of one evaluation.

A point ``x`` (one coordinate per :class:`~atm_dnf.search.spec.Dimension`)
sets each searched generator parameter to its value (a drawn range
``[lo, hi]`` of ``random_pairwise`` becomes ``[x, x]``), generates encounter
0 of ``search.encounter_seed`` (so the random sides and the parameters left
as ranges are the same draw for every point), then applies ``search.set``,
the searched scenario keys and ``planner.resolver``. With ``model = "both"``
an evaluation is the pair of :func:`atm_dnf.run.comparison.comparison_scenarios`.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from atm_dnf.batch.overrides import apply_overrides
from atm_dnf.errors import InputError
from atm_dnf.generators import GENERATORS, CommonParams, GeometryError, parse_generator_params
from atm_dnf.generators import generate_one as _generate_one
from atm_dnf.run.comparison import comparison_scenarios
from atm_dnf.scenario.model import Scenario

if TYPE_CHECKING:
    from atm_dnf.search.spec import SearchSpec


class Infeasible(Exception):
    """A point of the box that gives no valid encounter (the reason is the message)."""


def generator_fields(kind: str) -> dict[str, Any]:
    """Parameter name -> type hint of a generator (common and kind-specific parameters)."""
    hints: dict[str, Any] = {}
    for cls in (CommonParams, GENERATORS[kind].params_type):
        resolved = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hints[f.name] = resolved[f.name]
    return hints


def _inner(hint: Any) -> Any:
    """``X | None`` -> X."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if typing.get_origin(hint) is not tuple and len(args) == 1:
        return args[0]
    return hint


def is_range(hint: Any) -> bool:
    """True for ``tuple[float, float]`` (or ``| None``): a range the generator draws from."""
    return typing.get_origin(_inner(hint)) is tuple


def is_numeric_hint(hint: Any) -> bool:
    """True for a number, an optional number or a drawn range."""
    return is_range(hint) or _inner(hint) in (float, int)


def generator_value(hint: Any, value: Any) -> Any:
    """A searched value as the generator takes it: ``[x, x]`` for a drawn range."""
    return [value, value] if is_range(hint) else value


def point_values(spec: SearchSpec, x: Sequence[float]) -> dict[str, Any]:
    """Searched name -> value of the point ``x`` (choices by value)."""
    return {d.name: d.value(float(v)) for d, v in zip(spec.dimensions, x, strict=True)}


def evaluation_scenarios(
    spec: SearchSpec, resolver: str, x: Sequence[float]
) -> tuple[Scenario, ...]:
    """The scenario(s) of evaluating ``x`` for ``resolver``: one, or (kinematic, jsbsim).

    Raises
    ------
    Infeasible
        The generator admits no encounter at ``x`` or an override is invalid there.
    """
    values = point_values(spec, x)
    hints = generator_fields(spec.generator)
    params = dict(spec.params)
    overrides = dict(spec.set)
    for dim in spec.dimensions:
        if dim.scenario_key:
            overrides[dim.name] = values[dim.name]
        else:
            params[dim.name] = generator_value(hints[dim.name], values[dim.name])
    overrides["planner.resolver"] = resolver
    try:
        common, own = parse_generator_params(spec.generator, params, str(spec.path))
        encounter = _generate_one(spec.generator, spec.encounter_seed, 0, common, own)
        scenario = apply_overrides(encounter.scenario, overrides, str(spec.path))
    except GeometryError as err:
        raise Infeasible(str(err)) from None
    except InputError as err:
        raise Infeasible("; ".join(err.problems)) from None
    if spec.model == "both":
        return comparison_scenarios(scenario)
    return (scenario,)


def probe_problems(spec: SearchSpec) -> list[str]:
    """Problems found by building the box's centre, and each scenario key at its bounds.

    Catches what only a built scenario shows (a scenario key's value out of
    its range, a profile the model needs, a box whose centre admits no
    encounter) before anything runs.
    """
    centre = [0.0 if d.integer else 0.5 * (d.lo + d.hi) for d in spec.dimensions]
    lines: list[str] = []
    points: list[tuple[str, list[float]]] = [("centre", centre)]
    for i, dim in enumerate(spec.dimensions):
        if dim.scenario_key:
            for bound in (dim.lo, dim.hi):
                point = list(centre)
                point[i] = bound
                points.append((dim.name, point))
    for what, point in points:
        for resolver in spec.resolvers:
            try:
                evaluation_scenarios(spec, resolver, point)
            except Infeasible as err:
                label = "search.box" if what == "centre" else f"search.box.{what}"
                line = f"{spec.path}: {label}: expected a valid encounter at the {what}"
                line += f" of the box, got: {err}"
                if line not in lines:
                    lines.append(line)
    return lines
