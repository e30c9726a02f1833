"""When a JSBSim aircraft has failed: stall, loss of control, ground contact, NaN.

Where it sits: :class:`~atm_dnf.dynamics.jsbsim_model.JSBSimModel` checks every
aircraft's :class:`~atm_dnf.dynamics.jsbsim_fdm.FdmSample` at the end of each
step (and the Python autopilot at each of its ticks). The fast check compares
in JSBSim's units against thresholds converted once; only a failed aircraft
goes through the slow path that names the limit in SI.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.dynamics.jsbsim_fdm import FdmSample
from atm_dnf.units import ft_to_m, m_to_ft


class FailureThresholds(NamedTuple):
    """One aircraft's failure thresholds: in :class:`FdmSample`'s units for the check,
    and as the profile states them (SI) for the message.

    Attributes
    ----------
    min_agl_ft : float
        Height above ground below which it has hit the ground [ft].
    stall_alpha_rad : float
        Angle of attack beyond which it has stalled [rad].
    min_airspeed_fps : float
        True airspeed below which it has stalled [ft/s].
    max_bank_rad, min_pitch_rad, max_pitch_rad : float
        Attitude beyond which control is lost [rad].
    min_agl_m : float
        ``min_agl_ft`` in metres, as the profile states it.
    min_speed_fraction, min_speed_mps : float
        ``min_airspeed_fps`` is their product in feet per second.
    """

    min_agl_ft: float
    stall_alpha_rad: float
    min_airspeed_fps: float
    max_bank_rad: float
    min_pitch_rad: float
    max_pitch_rad: float
    min_agl_m: float
    min_speed_fraction: float
    min_speed_mps: float

    @classmethod
    def from_si(
        cls,
        *,
        min_agl_m: float,
        stall_alpha_rad: float,
        min_speed_fraction: float,
        min_speed_mps: float,
        max_bank_rad: float,
        min_pitch_rad: float,
        max_pitch_rad: float,
    ) -> FailureThresholds:
        """The thresholds of a profile's ``[failure]`` table and its minimum speed [m/s]."""
        return cls(
            min_agl_ft=m_to_ft(min_agl_m),
            stall_alpha_rad=stall_alpha_rad,
            min_airspeed_fps=m_to_ft(min_speed_fraction * min_speed_mps),
            max_bank_rad=max_bank_rad,
            min_pitch_rad=min_pitch_rad,
            max_pitch_rad=max_pitch_rad,
            min_agl_m=min_agl_m,
            min_speed_fraction=min_speed_fraction,
            min_speed_mps=min_speed_mps,
        )


def check_samples(samples: Sequence[FdmSample], thresholds: Sequence[FailureThresholds]) -> None:
    """Raise :class:`FlightModelFailure` for the first aircraft that has failed.

    Parameters
    ----------
    samples : sequence of FdmSample, length N
    thresholds : sequence of FailureThresholds, length N
    """
    for i, (s, lim) in enumerate(zip(samples, thresholds, strict=True)):
        if not math.isfinite(sum(s)):  # NaN and +-inf propagate through the sum
            raise FlightModelFailure("non_finite", i, "JSBSim state became NaN or infinite")
        if (
            s.agl_ft < lim.min_agl_ft
            or s.alpha_rad > lim.stall_alpha_rad
            or s.airspeed_fps < lim.min_airspeed_fps
            or abs(s.bank_rad) > lim.max_bank_rad
            or not lim.min_pitch_rad <= s.pitch_rad <= lim.max_pitch_rad
        ):
            raise describe_failure(i, s, lim)


def describe_failure(i: int, sample: FdmSample, lim: FailureThresholds) -> FlightModelFailure:
    """The failure of aircraft ``i``, naming the first limit it broke (in SI)."""
    agl_m = ft_to_m(sample.agl_ft)
    if agl_m < lim.min_agl_m:
        return FlightModelFailure(
            "ground_contact", i, f"height above ground {agl_m:.1f} m < {lim.min_agl_m:g} m"
        )
    alpha, speed = sample.alpha_rad, ft_to_m(sample.airspeed_fps)
    if alpha > lim.stall_alpha_rad:
        return FlightModelFailure(
            "stall",
            i,
            f"angle of attack {math.degrees(alpha):.1f} deg > stall angle "
            f"{math.degrees(lim.stall_alpha_rad):.1f} deg",
        )
    if speed < lim.min_speed_fraction * lim.min_speed_mps:
        return FlightModelFailure(
            "stall",
            i,
            f"airspeed {speed:.1f} m/s < {lim.min_speed_fraction:g} x minimum speed "
            f"{lim.min_speed_mps:g} m/s",
        )
    bank, pitch = sample.bank_rad, sample.pitch_rad
    if abs(bank) > lim.max_bank_rad:
        return FlightModelFailure(
            "loss_of_control",
            i,
            f"bank {math.degrees(bank):.1f} deg beyond {math.degrees(lim.max_bank_rad):.0f} deg",
        )
    return FlightModelFailure(
        "loss_of_control",
        i,
        f"pitch {math.degrees(pitch):.1f} deg outside "
        f"[{math.degrees(lim.min_pitch_rad):.0f}, {math.degrees(lim.max_pitch_rad):.0f}] deg",
    )
