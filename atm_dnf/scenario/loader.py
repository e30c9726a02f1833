"""Scenario files (TOML, ``schema_version = 1``) to :class:`Scenario` values.

Pipeline position: ``scenarios/*.toml --load/validate--> Scenario``. Everything
the user wrote is checked here, and every problem of a file is reported at
once: :func:`load_scenario` and :func:`parse_scenario` raise one
:class:`~atm_dnf.errors.InputError` with a line per problem, in the form
``FILE: key.path: expected ..., got ...``. Array indices in key paths count
from 0 (``agents[0]`` is the first ``[[agents]]`` table). Settings that the
chosen kinds ignore are warned about (:class:`~atm_dnf.errors.InputWarning`).

The file keys are the field names of :mod:`atm_dnf.scenario.model`, except
that a ``*_rad`` field is written ``*_deg`` in degrees (``attitude_deg``,
``goal_attitude_deg``); ``*_rad`` in radians is accepted too (exactly one of
the two), so that :func:`atm_dnf.scenario.writer.scenario_to_toml` can write
any radian value back exactly. Absent keys take the dataclass defaults; an
agent's ``attitude_deg`` and ``goal_attitude_deg`` default to zeros.
Unknown keys are errors. Each key is checked against
:data:`atm_dnf.scenario.schema.RULES`; checks that relate several keys
(rates dividing ``physics_hz``, overlapping agents, the workspace, aircraft
profiles, MAVLink system ids, the run's memory) live in
:mod:`atm_dnf.scenario.consistency`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from atm_dnf.scenario.consistency import check_consistency
from atm_dnf.scenario.model import Scenario
from atm_dnf.scenario.schema import SCENARIO_SCHEMA, SCHEMA_VERSION
from atm_dnf.scenario.writer import save_scenario, scenario_to_toml
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import show
from atm_dnf.validation.tables import INVALID, build, parse_table, read_toml

__all__ = [
    "SCHEMA_VERSION",
    "load_scenario",
    "parse_scenario",
    "read_toml",
    "save_scenario",
    "scenario_to_toml",
]


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        A TOML file of ``schema_version = 1``.

    Returns
    -------
    Scenario
        With ``source`` set to ``path``.

    Raises
    ------
    InputError
        One line per problem: unreadable file, TOML syntax (with line and
        column), missing / unknown / ill-typed keys, inconsistent settings.
    """
    path = Path(path)
    return parse_scenario(read_toml(path), path)


def parse_scenario(mapping: Mapping[str, Any], source: str | Path = "<scenario>") -> Scenario:
    """Validate a scenario table (as read from TOML) and build the Scenario.

    Parameters
    ----------
    mapping : mapping
        The top-level TOML table (arrays may be lists or tuples).
    source : str or Path
        How the input is named in problem lines; a Path is kept as
        ``Scenario.source``.

    Raises
    ------
    InputError
        Every problem found, one line each (warnings are emitted first).
    """
    problems = Problems(str(source))
    parsed = parse_table(SCENARIO_SCHEMA, Scenario, mapping, "", problems)
    if parsed is not INVALID:
        version = parsed.get("schema_version")
        if version not in (INVALID, None) and version != SCHEMA_VERSION:
            expected = f"{SCHEMA_VERSION} (the version this atm-dnf reads)"
            problems.insert_first("schema_version", expected, show(version))
        check_consistency(parsed, problems)
    problems.raise_if_any()
    scenario = build(SCENARIO_SCHEMA, Scenario, parsed)
    return dataclasses.replace(scenario, source=source if isinstance(source, Path) else None)
