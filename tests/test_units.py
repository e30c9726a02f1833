"""JSBSim's imperial units: exact constants, round trips, and the same bits as inline arithmetic."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import atm_dnf
from atm_dnf.units import FT_M, KT_MPS, ft_to_m, kt_to_mps, m_to_ft, mps_to_kt

ROUND_TRIP_TOL = 1e-12  # [m], [m/s]: one multiplication and one division in double precision
UNIT_NAMES = {"FT_M", "KT_MPS", "LBF_N"}


def test_unit_constants_are_exact() -> None:
    assert FT_M == 0.3048
    assert KT_MPS == pytest.approx(0.514444444, abs=1e-9)
    assert ft_to_m(m_to_ft(1234.5)) == pytest.approx(1234.5, abs=ROUND_TRIP_TOL)
    assert kt_to_mps(mps_to_kt(51.0)) == pytest.approx(51.0, abs=ROUND_TRIP_TOL)


def test_floats_stay_floats_and_arrays_stay_arrays() -> None:
    """The JSBSim loop converts scalars: no numpy scalar, and the inline arithmetic's bits."""
    value = 164.04199475065616
    assert type(ft_to_m(value)) is float
    assert ft_to_m(value) == value * FT_M
    assert m_to_ft(value) == value / FT_M
    assert mps_to_kt(value) == value / KT_MPS
    arr = np.array([1.0, 2.5, 1000.0])
    assert isinstance(ft_to_m(arr), np.ndarray)
    np.testing.assert_array_equal(ft_to_m(arr), arr * FT_M)


def test_no_module_outside_units_names_a_unit_constant() -> None:
    """Feet and knots live in atm_dnf/units.py only: no other module of the package
    imports FT_M, KT_MPS or LBF_N or writes 0.3048 or 1852 (conversions go through the
    functions)."""
    package = Path(atm_dnf.__file__).parent
    offenders = []
    for path in sorted(package.rglob("*.py")):
        if path.name == "units.py" and path.parent == package:
            continue
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            names: set[str] = set()
            if isinstance(node, ast.ImportFrom):
                names = {alias.name for alias in node.names}
            elif isinstance(node, ast.Name):
                names = {node.id}
            elif isinstance(node, ast.Attribute):
                names = {node.attr}
            elif isinstance(node, ast.Constant) and node.value in (0.3048, 1852.0):
                names = {repr(node.value)}
            if names & UNIT_NAMES or names & {"0.3048", "1852.0"}:
                offenders.append(f"{path.relative_to(package)}:{getattr(node, 'lineno', 0)}")
    assert offenders == []
