"""The paper's kinematic model, eq. (1), vectorised over N agents.

    d/dt position = u * J(elevation, azimuth),   d/dt (bank, elevation, azimuth) = omega

Integration scheme: the commands are a zero-order hold between planner ticks
(the control law is discontinuous, through sgn(P_i), so it is sampled, never
evaluated inside an integrator stage). With (u, omega) constant over a step the
angles are exactly linear in time, and the position is the integral of the
smooth function u * J(angles(t)); it is integrated with Simpson's rule, which
is what classical RK4 reduces to for a right-hand side depending on time
only (local error O(dt^5)). No adaptive solver is used: a step-size controller
would chase the discontinuities of the law.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from atm_dnf.dynamics.base import FlightModel, clip_to_envelope
from atm_dnf.state import (
    AZIMUTH,
    ELEVATION,
    Commands,
    FleetState,
    FloatArray,
    forward_unit_vector,
    wrap_angle,
)


class KinematicModel(FlightModel):
    """Extended 3D unicycle of eq. (1).

    Inactive agents (``state.active`` False) do not move. Azimuth is kept
    wrapped to (-pi, pi]; elevation is not wrapped and, under the paper policy,
    not bounded (logged elevations reached 98.6, 719 and -1,081 degrees; angle
    errors are wrapped where they are used); the envelope clips it in flyable mode.
    With an envelope, every step flies the commands clipped by
    :func:`~atm_dnf.dynamics.base.clip_to_envelope` against the state at its start.

    The state's ``euler_rates_radps`` are the (clipped) Euler-angle rates omega of
    the step just flown (zero at the reset); its body rates (p, q, r)
    (:meth:`~atm_dnf.state.FleetState.body_rates`) are those through the 3-2-1
    kinematic relation at the attitude reached
    (:func:`~atm_dnf.state.body_rates_from_euler_rates`).
    """

    def _reset(self, initial: FleetState) -> FleetState:
        # not commanded yet: the angles are still, so are the body axes
        return dataclasses.replace(
            initial, body_rates_radps=None, euler_rates_radps=np.zeros((initial.n_agents, 3))
        )

    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        state = self.state
        if self.envelope is not None:
            clipped = clip_to_envelope(commands, state, self.envelope, dt_s)
            commands = clipped.commands
            self.last_saturated = clipped.saturated
        u = np.where(state.active, commands.u_mps, 0.0)
        omega = np.where(state.active[:, None], commands.omega_radps, 0.0)
        angles0 = state.orientation_rad
        angles_mid = angles0 + 0.5 * dt_s * omega
        angles1 = angles0 + dt_s * omega
        j0, jm, j1 = _forward_unit_vectors((angles0, angles_mid, angles1))
        displacement = (dt_s / 6.0) * u[:, None] * (j0 + 4.0 * jm + j1)
        orientation = angles1  # a new array: wrapped in place
        orientation[:, AZIMUTH] = wrap_angle(orientation[:, AZIMUTH])
        orientation[:, 0] = wrap_angle(orientation[:, 0])
        return FleetState(
            position_m=state.position_m + displacement,
            orientation_rad=orientation,
            speed_mps=u.astype(float, copy=False),  # np.where made a new array
            active=state.active.copy(),
            euler_rates_radps=omega,  # body rates derive from them when asked
        )


def _forward_unit_vectors(angles: tuple[FloatArray, ...]) -> FloatArray:
    """J(n_2) at several attitudes in one call (elementwise, so the same bits).

    Parameters
    ----------
    angles : tuple of S ndarrays, shape (N, 3)
        (bank, elevation, azimuth) [rad].

    Returns
    -------
    ndarray, shape (S, N, 3)
        Row s is ``forward_unit_vector`` of ``angles[s]``.
    """
    n = angles[0].shape[0]
    elevation = np.empty((len(angles), n))
    azimuth = np.empty((len(angles), n))
    for k, a in enumerate(angles):
        elevation[k] = a[:, ELEVATION]
        azimuth[k] = a[:, AZIMUTH]
    return forward_unit_vector(elevation, azimuth)
