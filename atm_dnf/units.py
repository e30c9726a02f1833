"""Feet, knots and pounds-force: the only module that knows JSBSim's imperial units.

Everything in atm-dnf is SI; JSBSim reads and writes feet, feet per second and
knots (``position/h-agl-ft``, ``velocities/vt-fps``, ``ic/h-sl-ft``,
``ic/vt-kts``). Every conversion goes through the functions below, which take
a float or a float array and return the same kind: ``x * FT_M`` exactly, so a
conversion here gives the bits the inline arithmetic gave. (``analysis/``
keeps its own foot for the separation minima because it must not import the
simulator's package.)
"""

from __future__ import annotations

from typing import overload

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

FT_M = 0.3048  # [m / ft] exact
KT_MPS = 1852.0 / 3600.0  # [m/s / kt] exact
LBF_N = 4.4482216152605  # [N / lbf]
G0_MPS2 = 9.80665  # [m/s^2] standard gravity


@overload
def ft_to_m(value_ft: float) -> float: ...
@overload
def ft_to_m(value_ft: FloatArray) -> FloatArray: ...
def ft_to_m(value_ft: float | FloatArray) -> float | FloatArray:
    """Feet (or feet per second) -> metres (per second)."""
    return value_ft * FT_M


@overload
def m_to_ft(value_m: float) -> float: ...
@overload
def m_to_ft(value_m: FloatArray) -> FloatArray: ...
def m_to_ft(value_m: float | FloatArray) -> float | FloatArray:
    """Metres (per second) -> feet (per second)."""
    return value_m / FT_M


@overload
def kt_to_mps(value_kt: float) -> float: ...
@overload
def kt_to_mps(value_kt: FloatArray) -> FloatArray: ...
def kt_to_mps(value_kt: float | FloatArray) -> float | FloatArray:
    """Knots -> metres per second."""
    return value_kt * KT_MPS


@overload
def mps_to_kt(value_mps: float) -> float: ...
@overload
def mps_to_kt(value_mps: FloatArray) -> FloatArray: ...
def mps_to_kt(value_mps: float | FloatArray) -> float | FloatArray:
    """Metres per second -> knots."""
    return value_mps / KT_MPS
