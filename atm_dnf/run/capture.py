"""Arrival for aircraft that cannot stop: the capture region of the flyable policy.

An aircraft is captured when its centre is within ``radius_m`` of its goal and
its azimuth within ``heading_tol_rad`` of the goal azimuth. After capture it
either leaves the encounter (``after_capture = "leave"``: it is no longer
broadcast or planned for) or flies on as traffic holding the goal course at
cruise speed (``"continue"``). The default radius is the larger of twice the
protected radius and the turn radius at maximum speed, because a
region smaller than the turn radius can be circled forever without entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from atm_dnf.scenario.model import Scenario
from atm_dnf.state import (
    AZIMUTH,
    BANK,
    ELEVATION,
    BoolArray,
    Envelope,
    FleetState,
    FloatArray,
    wrap_angle,
)

#: Relative margin of the compiled capture screen (:func:`any_possibly_within`): a
#: distance within it of the radius goes to numpy's exact test (the screen's sum of
#: squares may round differently from numpy's by a few ulps, 1e-16 relative).
SCREEN_MARGIN = 1e-10


@dataclass(frozen=True)
class CaptureRule:
    """Capture region of every aircraft.

    Attributes
    ----------
    radius_m : ndarray, shape (N,)
        Capture radius [m].
    heading_tol_rad : float
        Azimuth tolerance [rad].
    after_capture : str
        ``"leave"`` or ``"continue"``.
    k_phi : tuple of 3 floats
        Gains used to hold the goal course after capture [1/s].
    """

    radius_m: FloatArray
    heading_tol_rad: float
    after_capture: str
    k_phi: tuple[float, float, float]

    @staticmethod
    def from_scenario(scenario: Scenario, envelope: Envelope | None) -> CaptureRule | None:
        """The scenario's capture rule, or None outside the flyable policy."""
        if scenario.simulation.speed_policy != "flyable" or envelope is None:
            return None
        radii = np.array([a.radius_m for a in scenario.agents], dtype=float)
        if scenario.planner.capture_radius_m is not None:
            radius = np.full(scenario.n_agents, scenario.planner.capture_radius_m)
        else:
            # the flyable planner often flies at maximum speed: its turn radius is the largest
            turn_radius = envelope.max_speed_mps / envelope.max_turn_rate_radps
            radius = np.maximum(2.0 * radii, turn_radius)
        return CaptureRule(
            radius_m=radius,
            heading_tol_rad=float(np.radians(scenario.planner.capture_heading_deg)),
            after_capture=scenario.simulation.after_capture,
            k_phi=tuple(scenario.planner.k_phi),  # type: ignore[arg-type]
        )

    def captured(
        self, state: FleetState, goal_m: FloatArray, goal_attitude_rad: FloatArray
    ) -> BoolArray:
        """Which aircraft are inside their capture region now, shape (N,).

        Parameters
        ----------
        state : FleetState
            Current state, N aircraft.
        goal_m : ndarray, shape (N, 3)
            Goals, NED [m].
        goal_attitude_rad : ndarray, shape (N, 2)
            Goal (elevation, azimuth) [rad].
        """
        if not any_possibly_within(state.position_m, goal_m, self.radius_m):
            return np.zeros(state.n_agents, dtype=bool)  # the usual case: nobody near a goal
        offset = state.position_m - goal_m
        # the Euclidean norm as numpy.linalg.norm(axis=1) computes it, without its checks
        distance = np.sqrt(np.add.reduce(offset * offset, axis=1))
        near = distance <= self.radius_m
        if not near.any():
            return near
        heading_error = np.abs(
            wrap_angle(state.orientation_rad[:, AZIMUTH] - goal_attitude_rad[:, 1])
        )
        return near & (heading_error <= self.heading_tol_rad)


@njit(cache=True)
def any_possibly_within(position_m: FloatArray, goal_m: FloatArray, radius_m: FloatArray) -> bool:
    """Whether any aircraft may be within its radius of its goal (a conservative screen).

    False only if every aircraft's distance exceeds ``radius * (1 + SCREEN_MARGIN)``
    (a NaN position is never within), so that False means numpy's exact test finds
    nobody within.

    Parameters
    ----------
    position_m, goal_m : ndarray, shape (N, 3)
        Positions and goals, NED [m].
    radius_m : ndarray, shape (N,)
        Capture radii [m].
    """
    for i in range(position_m.shape[0]):
        d2 = 0.0
        for c in range(3):
            gap = position_m[i, c] - goal_m[i, c]
            d2 += gap * gap
        reach = radius_m[i] * (1.0 + SCREEN_MARGIN)
        if d2 <= reach * reach or math.isnan(reach):
            return True
    return False


def hold_goal_commands(
    state: FleetState, goal_attitude_rad: FloatArray, envelope: Envelope | None, rule: CaptureRule
) -> tuple[FloatArray, FloatArray]:
    """Commands that fly the goal course at cruise speed with wings level.

    Returns
    -------
    u_mps : ndarray, shape (N,)
    omega_radps : ndarray, shape (N, 3)
    """
    k1, k2, k3 = rule.k_phi
    u = envelope.cruise_speed_mps.copy() if envelope is not None else state.speed_mps.copy()
    angles = state.orientation_rad
    omega = np.empty((angles.shape[0], 3))
    omega[:, BANK] = -k1 * wrap_angle(angles[:, BANK])
    omega[:, ELEVATION] = -k2 * (angles[:, ELEVATION] - goal_attitude_rad[:, 0])
    omega[:, AZIMUTH] = -k3 * wrap_angle(angles[:, AZIMUTH] - goal_attitude_rad[:, 1])
    return u, omega
