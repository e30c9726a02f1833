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

import numpy as np

from atm_dnf.batch.overrides import apply_overrides
from atm_dnf.errors import InputError
from atm_dnf.generators import GENERATORS, CommonParams, GeometryError, parse_generator_params
from atm_dnf.generators import generate_one as _generate_one
from atm_dnf.scenario.model import Scenario

if TYPE_CHECKING:
    from atm_dnf.search.spec import SearchSpec


class Infeasible(Exception):
    """A point of the box that gives no valid encounter (the reason is the message).

    Attributes
    ----------
    geometry : bool
        True when the generator found no geometry (other points may fit),
        False when a value is invalid (an override out of its range).
    """

    def __init__(self, reason: str, *, geometry: bool) -> None:
        super().__init__(reason)
        self.geometry = geometry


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
        raise Infeasible(str(err), geometry=True) from None
    except InputError as err:
        raise Infeasible("; ".join(err.problems), geometry=False) from None
    if spec.model == "both":
        from atm_dnf.run.comparison import comparison_scenarios  # loads the simulator

        return comparison_scenarios(scenario)
    return (scenario,)


PROBE_POINTS = 64
"""Seeded uniform points tried when the box's centre admits no geometry."""


def _builds(spec: SearchSpec, point: Sequence[float]) -> Infeasible | None:
    """None when ``point`` gives every resolver's scenarios, else why not."""
    for resolver in spec.resolvers:
        try:
            evaluation_scenarios(spec, resolver, point)
        except Infeasible as err:
            return err
    return None


def probe_problems(spec: SearchSpec) -> list[str]:
    """Problems found by building scenarios of the box before anything runs.

    Builds the box's centre (when no geometry fits there, the first of
    :data:`PROBE_POINTS` seeded uniform points that fits) and each scenario
    key at both bounds: catches a scenario key's value out of its range, a
    profile the model needs, or a box where no encounter fits.
    """
    centre = [0.0 if d.integer else 0.5 * (d.lo + d.hi) for d in spec.dimensions]
    why = _builds(spec, centre)
    if why is not None and why.geometry:
        rng = np.random.default_rng(0)
        for _ in range(PROBE_POINTS):
            point = [
                float(rng.integers(0, int(d.hi) + 1)) if d.integer else rng.uniform(d.lo, d.hi)
                for d in spec.dimensions
            ]
            if _builds(spec, point) is None:
                centre, why = point, None
                break
    if why is not None:
        where = "centre" if not why.geometry else f"centre or {PROBE_POINTS} random points"
        return [f"{spec.path}: search.box: expected encounters in the box ({where}), got: {why}"]
    lines: list[str] = []
    for i, dim in enumerate(spec.dimensions):
        if not dim.scenario_key:
            continue
        for bound in (dim.lo, dim.hi):
            point = list(centre)
            point[i] = bound
            err = _builds(spec, point)
            if err is not None and not err.geometry:
                lines.append(
                    f"{spec.path}: search.box.{dim.name}: expected bounds the scenario accepts,"
                    f" got {bound!r}: {err}"
                )
                break
    return lines
