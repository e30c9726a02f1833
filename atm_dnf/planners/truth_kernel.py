"""The truth tracks of ideal surveillance as one compiled gather.

Where it sits: :meth:`atm_dnf.planners.observation.ObservationBuilder.from_truth`
calls :func:`gather_truth_tracks` at every planner tick instead of some ten numpy
calls on arrays of a few aircraft (at a 10 Hz tick of a 6-DOF run the loop's Python
work runs right after the JSBSim frames, so each call costs more than its arithmetic).

The results are numpy's bit for bit: the velocities repeat the products of
:func:`atm_dnf.state.forward_unit_vector` in its order, and numba's ``math.sin`` and
``math.cos`` call the same C library as numpy's float64 ``sin`` and ``cos``
(``tests/test_tick_kernels.py`` checks equality on random states, angles beyond
+-pi included).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from atm_dnf.state import FloatArray


@njit(cache=True)
def gather_truth_tracks(
    cols: np.ndarray,
    position_m: FloatArray,
    speed_mps: FloatArray,
    orientation_rad: FloatArray,
    radius_m: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position, velocity and radius of the true aircraft ``cols``, one entry each.

    Parameters
    ----------
    cols : ndarray of int64, shape (E,)
        Aircraft index of each entry.
    position_m : ndarray, shape (N, 3)
        True positions, NED [m].
    speed_mps : ndarray, shape (N,)
        True speeds [m/s].
    orientation_rad : ndarray, shape (N, 3)
        True (bank, elevation, azimuth) [rad].
    radius_m : ndarray, shape (N,)
        Protected radii [m].

    Returns
    -------
    position_m : ndarray, shape (E, 3)
    velocity_mps : ndarray, shape (E, 3)
        ``speed * [cos(az) cos(el), sin(az) cos(el), -sin(el)]`` [m/s], computed once
        per aircraft in :func:`~atm_dnf.state.forward_unit_vector`'s order.
    radius_m : ndarray, shape (E,)
    """
    n = speed_mps.shape[0]
    velocity = np.empty((n, 3))
    for j in range(n):
        el = orientation_rad[j, 1]
        az = orientation_rad[j, 2]
        ce = math.cos(el)
        velocity[j, 0] = speed_mps[j] * (math.cos(az) * ce)
        velocity[j, 1] = speed_mps[j] * (math.sin(az) * ce)
        velocity[j, 2] = speed_mps[j] * -math.sin(el)
    e = cols.shape[0]
    out_position = np.empty((e, 3))
    out_velocity = np.empty((e, 3))
    out_radius = np.empty(e)
    for k in range(e):
        j = cols[k]
        for c in range(3):
            out_position[k, c] = position_m[j, c]
            out_velocity[k, c] = velocity[j, c]
        out_radius[k] = radius_m[j]
    return out_position, out_velocity, out_radius
