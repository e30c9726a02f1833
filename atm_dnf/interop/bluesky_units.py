"""BlueSky's units and its ISA atmosphere, so that numbers written for BlueSky mean the same there.

BlueSky (``bluesky.tools.aero``, version 1.1.1) keeps SI inside and reads
scenario files in aviation units: altitudes in feet or ``FLnnn`` (100 ft),
speeds in knots of *calibrated* airspeed (CAS) or as a Mach number, headings
in degrees true. Its knot is 0.514444 m/s (not the exact 1852/3600): the CAS
written here uses BlueSky's value so that BlueSky's TAS comes back as ours.
The atmosphere is BlueSky's ISA (troposphere lapse -6.5 K/km to 11 km, an
isothermal stratosphere to 22 km), copied formula by formula; all functions
take and return floats in SI units.
"""

from __future__ import annotations

import math

from atm_dnf.units import ft_to_m

BLUESKY_KT_MPS = 0.514444  # [m/s] BlueSky's knot (aero.kts)
FL_M = ft_to_m(100.0)  # [m] one flight level
CASMACH_THRESHOLD_MPS = 2.0  # BlueSky: a speed in (0.1, 2) m/s is a Mach number

_P0 = 101325.0  # [Pa] sea-level pressure
_RHO0 = 1.225  # [kg/m^3] sea-level density
_T0 = 288.15  # [K]
_T_STRAT = 216.65  # [K]
_R = 287.05287  # [J/(kg K)]
_GAMMA = 1.40


def isa(h_m: float) -> tuple[float, float, float]:
    """BlueSky's ISA at altitude ``h_m`` [m]: pressure [Pa], density [kg/m^3], temperature [K]."""
    temp = max(_T0 - 0.0065 * h_m, _T_STRAT)
    rho_trop = 1.225 * (temp / 288.15) ** 4.256848030018761
    rho = rho_trop * math.exp(-max(0.0, h_m - 11000.0) / 6341.552161)
    return rho * _R * temp, rho, temp


def speed_of_sound_mps(h_m: float) -> float:
    """Speed of sound [m/s] at ``h_m`` [m]."""
    return math.sqrt(_GAMMA * _R * isa(h_m)[2])


def cas_to_tas(cas_mps: float, h_m: float) -> float:
    """Calibrated -> true airspeed [m/s] at ``h_m`` [m] (BlueSky's ``vcas2tas``)."""
    p, rho, _ = isa(h_m)
    qdyn = _P0 * ((1.0 + _RHO0 * cas_mps * cas_mps / (7.0 * _P0)) ** 3.5 - 1.0)
    return math.copysign(
        math.sqrt(7.0 * p / rho * ((1.0 + qdyn / p) ** (2.0 / 7.0) - 1.0)), cas_mps
    )


def tas_to_cas(tas_mps: float, h_m: float) -> float:
    """True -> calibrated airspeed [m/s] at ``h_m`` [m] (BlueSky's ``vtas2cas``)."""
    p, rho, _ = isa(h_m)
    qdyn = p * ((1.0 + rho * tas_mps * tas_mps / (7.0 * p)) ** 3.5 - 1.0)
    return math.copysign(
        math.sqrt(7.0 * _P0 / _RHO0 * ((qdyn / _P0 + 1.0) ** (2.0 / 7.0) - 1.0)), tas_mps
    )


def mach_to_tas(mach: float, h_m: float) -> float:
    """Mach number -> true airspeed [m/s] at ``h_m`` [m]."""
    return mach * speed_of_sound_mps(h_m)


def kt_to_mps(value_kt: float) -> float:
    """BlueSky knots -> m/s."""
    return value_kt * BLUESKY_KT_MPS


def mps_to_kt(value_mps: float) -> float:
    """m/s -> BlueSky knots."""
    return value_mps / BLUESKY_KT_MPS
