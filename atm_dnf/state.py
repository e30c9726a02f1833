"""Value types that flow between the pipeline stages.

Every array keeps its agent axis, even for one agent: ``(N,)``, ``(N, 3)``.
Frames: positions in the local NED frame of the scenario [m]; orientation is the
paper's (bank, elevation, azimuth) triple [rad], elevation positive up (climbing),
azimuth clockwise from north.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

BANK, ELEVATION, AZIMUTH = 0, 1, 2


def forward_unit_vector(elevation_rad: FloatArray, azimuth_rad: FloatArray) -> FloatArray:
    """J(n_2) of eq. (1): the body's forward axis in NED.

    Parameters
    ----------
    elevation_rad, azimuth_rad : array_like, shape (...)
        Elevation (positive climbs) and azimuth [rad].

    Returns
    -------
    ndarray, shape (..., 3)
        ``[cos(az) cos(el), sin(az) cos(el), -sin(el)]``.
    """
    el = np.asarray(elevation_rad, dtype=float)
    az = np.asarray(azimuth_rad, dtype=float)
    ce = np.cos(el)
    if el.shape != az.shape:  # broadcasting azimuths: the general (and slower) stack
        return np.stack([np.cos(az) * ce, np.sin(az) * ce, -np.sin(el)], axis=-1)
    # Same products as the stack, written into their columns (no temporaries to copy).
    out = np.empty((*el.shape, 3))
    np.multiply(np.cos(az), ce, out=out[..., 0])
    np.multiply(np.sin(az), ce, out=out[..., 1])
    np.negative(np.sin(el), out=out[..., 2])
    return out


def body_rates_from_euler_rates(
    orientation_rad: FloatArray, euler_rates_radps: FloatArray
) -> FloatArray:
    """Body rates (p, q, r) of a 3-2-1 (yaw, pitch, roll) attitude from its Euler-angle rates.

    The project's (bank, elevation, azimuth) are that sequence's (roll phi, pitch
    theta, yaw psi): the body's forward axis is J(elevation, azimuth) of eq. (1)
    (:func:`forward_unit_vector`), which is the 3-2-1 rotation's first column. The
    standard kinematic relation::

        p = phi' - psi' sin(theta)
        q = theta' cos(phi) + psi' sin(phi) cos(theta)
        r = -theta' sin(phi) + psi' cos(phi) cos(theta)

    Parameters
    ----------
    orientation_rad : ndarray, shape (N, 3)
        (bank, elevation, azimuth) [rad].
    euler_rates_radps : ndarray, shape (N, 3)
        Their rates (the paper's omega) [rad/s].

    Returns
    -------
    ndarray, shape (N, 3)
        (p, q, r) about the body's forward, right and down axes [rad/s].
    """
    phi = orientation_rad[:, BANK]
    theta = orientation_rad[:, ELEVATION]
    d_phi, d_theta, d_psi = (euler_rates_radps[:, k] for k in range(3))
    sp, cp = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    return np.stack(
        [d_phi - d_psi * st, d_theta * cp + d_psi * sp * ct, -d_theta * sp + d_psi * cp * ct],
        axis=-1,
    )


def wrap_angle(angle_rad: FloatArray | float) -> FloatArray:
    """Wrap angles to (-pi, pi] [rad]; shape is preserved."""
    return np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)


@dataclass(frozen=True)
class FleetState:
    """The true state of every aircraft at one instant.

    Attributes
    ----------
    position_m : ndarray, shape (N, 3)
        Centre positions in local NED [m].
    orientation_rad : ndarray, shape (N, 3)
        (bank, elevation, azimuth) [rad]. For the 6-DOF model elevation and
        azimuth are those of the velocity vector (flight-path angle, course).
    speed_mps : ndarray, shape (N,)
        Signed speed along the forward axis [m/s] (negative only in the paper's
        reversing law on the kinematic model).
    active : ndarray of bool, shape (N,)
        False once an aircraft has left the encounter.
    body_rates_radps : ndarray, shape (N, 3), or None
        Body angular rates (p, q, r) about the body's forward, right and down
        axes [rad/s], where the flight model has them (JSBSim's
        ``velocities/p-rad_sec`` ...).
    euler_rates_radps : ndarray, shape (N, 3), or None
        Rates of (bank, elevation, azimuth) [rad/s] the model flew into this
        state (the kinematic model's omega), where it has those instead: the
        body rates derive from them on demand (:meth:`body_rates`), so a
        physics step does not pay for rates nobody reads.
    """

    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: FloatArray
    active: BoolArray = field(default_factory=lambda: np.ones(0, dtype=bool))
    body_rates_radps: FloatArray | None = None
    euler_rates_radps: FloatArray | None = None

    def __post_init__(self) -> None:
        n = self.position_m.shape[0]
        if self.active.shape != (n,):
            object.__setattr__(self, "active", np.ones(n, dtype=bool))
        check_shape("position_m", self.position_m, (n, 3))
        check_shape("orientation_rad", self.orientation_rad, (n, 3))
        check_shape("speed_mps", self.speed_mps, (n,))
        if self.body_rates_radps is not None:
            check_shape("body_rates_radps", self.body_rates_radps, (n, 3))
        if self.euler_rates_radps is not None:
            check_shape("euler_rates_radps", self.euler_rates_radps, (n, 3))

    def body_rates(self) -> FloatArray | None:
        """Body rates (p, q, r) [rad/s], shape (N, 3): ``body_rates_radps`` if given, else
        derived from ``euler_rates_radps`` (:func:`body_rates_from_euler_rates`), else None
        (the model gives neither: MAVLink's encoder then sends the rates of the sent
        angles between broadcasts)."""
        if self.body_rates_radps is not None:
            return self.body_rates_radps
        if self.euler_rates_radps is not None:
            return body_rates_from_euler_rates(self.orientation_rad, self.euler_rates_radps)
        return None

    @property
    def n_agents(self) -> int:
        """Number of aircraft N."""
        return int(self.position_m.shape[0])

    @property
    def velocity_mps(self) -> FloatArray:
        """Velocity ``speed * J`` in NED [m/s], shape (N, 3)."""
        j = forward_unit_vector(
            self.orientation_rad[:, ELEVATION], self.orientation_rad[:, AZIMUTH]
        )
        return self.speed_mps[:, None] * j

    def copy(self) -> FleetState:
        """Deep copy (arrays are copied)."""
        return FleetState(
            self.position_m.copy(),
            self.orientation_rad.copy(),
            self.speed_mps.copy(),
            self.active.copy(),
            None if self.body_rates_radps is None else self.body_rates_radps.copy(),
            None if self.euler_rates_radps is None else self.euler_rates_radps.copy(),
        )


@dataclass(frozen=True)
class Commands:
    """The paper's input v = (u, omega1, omega2, omega3) for every aircraft.

    Attributes
    ----------
    u_mps : ndarray, shape (N,)
        Forward speed command [m/s].
    omega_radps : ndarray, shape (N, 3)
        Euler angle rates (bank, elevation, azimuth) [rad/s].
    """

    u_mps: FloatArray
    omega_radps: FloatArray

    def __post_init__(self) -> None:
        n = self.u_mps.shape[0]
        check_shape("u_mps", self.u_mps, (n,))
        check_shape("omega_radps", self.omega_radps, (n, 3))

    @property
    def n_agents(self) -> int:
        """Number of aircraft N."""
        return int(self.u_mps.shape[0])

    @staticmethod
    def zeros(n_agents: int) -> Commands:
        """All-zero commands for ``n_agents`` aircraft."""
        return Commands(np.zeros(n_agents), np.zeros((n_agents, 3)))


@dataclass(frozen=True)
class Envelope:
    """Per-aircraft flight envelope used by the ``flyable`` speed policy.

    All arrays have shape (N,). Angles [rad], rates [rad/s], speeds [m/s].

    Attributes
    ----------
    min_speed_mps, cruise_speed_mps, max_speed_mps : ndarray
        Minimum, cruise and maximum airspeed.
    max_bank_rad : ndarray
        Bank limit.
    max_climb_rad, max_descent_rad : ndarray
        Flight-path angle limits (both positive numbers).
    max_turn_rate_radps : ndarray
        Azimuth-rate limit.
    max_elevation_rate_radps : ndarray
        Flight-path-angle rate limit.
    max_accel_mps2 : ndarray
        Longitudinal acceleration limit.
    """

    min_speed_mps: FloatArray
    cruise_speed_mps: FloatArray
    max_speed_mps: FloatArray
    max_bank_rad: FloatArray
    max_climb_rad: FloatArray
    max_descent_rad: FloatArray
    max_turn_rate_radps: FloatArray
    max_elevation_rate_radps: FloatArray
    max_accel_mps2: FloatArray

    @property
    def n_agents(self) -> int:
        """Number of aircraft N."""
        return int(self.min_speed_mps.shape[0])


def check_shape(name: str, array: NDArray[np.generic], shape: tuple[int, ...]) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``array.shape == shape``."""
    if array.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {array.shape}")
