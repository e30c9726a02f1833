"""Aircraft profile values (SI units, radians) and the rate JSBSim flies them at.

:class:`AircraftProfile` is what the flight models use; the ``*Section``
classes and :class:`ProfileFile` mirror the file's tables one to one, so
that :mod:`atm_dnf.profiles.loader` checks a file with the same table
checker as a scenario (:mod:`atm_dnf.validation.tables`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from autopilot import AutopilotGains, AutopilotLimits

JSBSIM_HZ = 120
"""[Hz] JSBSim's frame rate in atm-dnf (JSBSim's default ``dt`` = 1/120 s).

Declared once, here, below both users: the scenario checks (``physics_hz``
and ``autopilot_hz`` of ``model = "jsbsim"`` must divide it) and the JSBSim
flight model (:mod:`atm_dnf.dynamics.jsbsim_fdm` sets ``dt`` from it), so
that validating a scenario never loads JSBSim.
"""

G_MPS2 = 9.80665
"""[m/s^2] standard gravity (the envelope's feasible turn rate)."""


@dataclass(frozen=True)
class EnvelopeSpec:
    """Flight envelope of one airframe at its reference altitude (SI, radians).

    Speeds are true airspeeds [m/s] at ``reference_alt_m``.
    """

    reference_alt_m: float
    min_speed_mps: float
    cruise_speed_mps: float
    max_speed_mps: float
    max_bank_rad: float
    max_roll_rate_radps: float
    max_climb_rad: float
    max_descent_rad: float
    max_turn_rate_radps: float
    max_elevation_rate_radps: float
    max_accel_mps2: float
    min_trim_alt_m: float
    max_trim_alt_m: float

    @property
    def min_turn_radius_m(self) -> float:
        """Radius of the tightest turn the envelope guarantees at every speed [m].

        The turn-rate limit holds at every envelope speed, so at the maximum
        speed the turn radius is ``max_speed / max_turn_rate``; a capture region
        smaller than that can be circled forever without being entered.
        """
        return self.max_speed_mps / self.max_turn_rate_radps


@dataclass(frozen=True)
class FailureLimits:
    """Beyond these a 6-DOF run stops with a :class:`FlightModelFailure`.

    Attributes
    ----------
    stall_alpha_rad : float
        Angle of attack of the lift peak (``stall``).
    min_speed_fraction : float
        ``stall`` also when airspeed < this fraction of ``min_speed_mps``.
    max_bank_rad : float
        ``loss_of_control`` beyond this bank.
    max_pitch_rad, min_pitch_rad : float
        ``loss_of_control`` outside this pitch range.
    min_agl_m : float
        ``ground_contact`` below this height above ground [m].
    """

    stall_alpha_rad: float
    min_speed_fraction: float
    max_bank_rad: float
    max_pitch_rad: float
    min_pitch_rad: float
    min_agl_m: float


@dataclass(frozen=True)
class JSBSimSection:
    """``[jsbsim]``: which JSBSim aircraft, which engine start-up, gear."""

    model: str
    engine: str  # "piston" | "jet"
    retract_gear: bool = False


@dataclass(frozen=True)
class CaptureSection:
    """``[capture]``: the default capture radius of the flyable policy [m]."""

    radius_m: float


@dataclass(frozen=True)
class ProfileFile:
    """A profile file's tables, checked but not yet related to each other."""

    schema_version: int
    name: str
    jsbsim: JSBSimSection
    envelope: EnvelopeSpec
    failure: FailureLimits
    capture: CaptureSection
    autopilot: AutopilotGains
    description: str = ""
    measured: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class AircraftProfile:
    """A validated aircraft profile.

    Attributes
    ----------
    name, description : str
    source : Path
        The file it was read from.
    jsbsim_model : str
        JSBSim aircraft name.
    piston : bool
        Piston engine(s): mixture and propeller advance are set at start-up.
    retract_gear : bool
        Retract the landing gear before the trim.
    envelope : EnvelopeSpec
    failure : FailureLimits
    capture_radius_m : float
        Default capture radius of the flyable policy [m] (>= the turn radius at
        the maximum speed, :attr:`EnvelopeSpec.min_turn_radius_m`).
    gains : AutopilotGains
    measured : dict of str to float
        The JSBSim measurements the envelope was chosen from.
    """

    name: str
    description: str
    source: Path
    jsbsim_model: str
    piston: bool
    retract_gear: bool
    envelope: EnvelopeSpec
    failure: FailureLimits
    capture_radius_m: float
    gains: AutopilotGains
    measured: Mapping[str, float] = field(default_factory=dict)

    def autopilot_limits(self) -> AutopilotLimits:
        """The envelope as the autopilot's limits (pitch range inside the failure range)."""
        env, fail = self.envelope, self.failure
        return AutopilotLimits(
            min_speed_mps=env.min_speed_mps,
            max_speed_mps=env.max_speed_mps,
            max_accel_mps2=env.max_accel_mps2,
            max_bank_rad=env.max_bank_rad,
            max_roll_rate_radps=env.max_roll_rate_radps,
            max_turn_rate_radps=env.max_turn_rate_radps,
            max_climb_rad=env.max_climb_rad,
            max_descent_rad=env.max_descent_rad,
            max_elevation_rate_radps=env.max_elevation_rate_radps,
            max_pitch_rad=0.6 * fail.max_pitch_rad,
            min_pitch_rad=0.6 * fail.min_pitch_rad,
        )
