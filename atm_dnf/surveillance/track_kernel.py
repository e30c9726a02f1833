"""The report store's compiled passes: the track rows of a planner tick, a fleet delivery.

Where it sits: :meth:`atm_dnf.surveillance.receiver.Receiver.track_rows` calls
:func:`track_arrays` at every planner tick, and
:meth:`~atm_dnf.surveillance.report_store.ReportStore.apply_fleet_arrays` calls
:func:`store_fleet_arrays` for every plain fleet broadcast instant that arrives
(a loop over the (datagram, receiver) pairs instead of some twenty numpy calls
on gathered indices: the same stores). Between two deliveries the stored
reports do not change, but the tracks built from them still do: their ages
grow with t, a track expires when its age passes ``max_age_s``, and a
dead-reckoned position moves with t. This kernel computes exactly those
t-dependent arrays (the derived angles and speeds are cached by the
:class:`~atm_dnf.surveillance.report_store.ReportStore` per stored report) with
the same operations, element by element, as
:meth:`~atm_dnf.surveillance.report_store.ReportStore.build` and the age
statistics in numpy, so the results are the same bit for bit (tested against
that build at every planner tick of lossy, latent and jittered runs).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from atm_dnf.state import BoolArray, FloatArray

PAIRWISE_BLOCK = 128  # numpy's pairwise summation: blocks of this size, 8 accumulators


@njit(cache=True)
def _block_sum(a: FloatArray, r: int, start: int, n: int) -> float:
    """numpy's pairwise sum of ``a[r, start:start + n]`` for ``n <= PAIRWISE_BLOCK``."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[r, start + i]
        return res
    acc = np.empty(8)
    for j in range(8):
        acc[j] = a[r, start + j]
    i = 8
    while i < n - n % 8:
        for j in range(8):
            acc[j] += a[r, start + i + j]
        i += 8
    res = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while i < n:
        res += a[r, start + i]
        i += 1
    return res


@njit(cache=True)
def _split(n: int) -> int:
    half = n // 2
    return half - half % 8


@njit(cache=True)
def _sum_2(a: FloatArray, r: int, start: int, n: int) -> float:
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, r, start, n)
    h = _split(n)
    return _block_sum(a, r, start, h) + _block_sum(a, r, start + h, n - h)


@njit(cache=True)
def _sum_3(a: FloatArray, r: int, start: int, n: int) -> float:
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, r, start, n)
    h = _split(n)
    return _sum_2(a, r, start, h) + _sum_2(a, r, start + h, n - h)


@njit(cache=True)
def row_sum(a: FloatArray, r: int) -> float:
    """``a.sum(axis=1)[r]`` of a C-contiguous (R, S) array, numpy's pairwise order (its
    recursion unrolled: exact for S up to ``MAX_PAIRWISE_ROW``)."""
    n = a.shape[1]
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, r, 0, n)
    h = _split(n)
    return _sum_3(a, r, 0, h) + _sum_3(a, r, h, n - h)


MAX_PAIRWISE_ROW = 8 * PAIRWISE_BLOCK  # [slots] row_sum's exact range (a store has <= 455)


@njit(cache=True)
def track_arrays(
    t_s: float,
    t_position_s: FloatArray,
    has_position: BoolArray,
    usable: BoolArray,
    position_m: FloatArray,
    velocity_mps: FloatArray,
    age_limit_s: float,
    dead_reckoning: bool,
    prev_valid: BoolArray,
    age_out: FloatArray,
    valid_out: BoolArray,
    position_out: FloatArray,
    age_sum_s: FloatArray,
    samples: np.ndarray,
) -> bool:
    """Ages, validity and (dead-reckoned) positions of R x S tracks at ``t_s`` [s].

    Parameters
    ----------
    t_s : float
        Time of the planner tick [s].
    t_position_s : ndarray, shape (R, S)
        Time of the newest position report [s] (``-inf`` where none).
    has_position, usable : ndarray of bool, shape (R, S)
        A position report exists; it exists and the slot is not the receiver's own.
    position_m, velocity_mps : ndarray, shape (R, S, 3)
        Reported position [m] and velocity [m/s], NED.
    age_limit_s : float
        Largest valid age [s] (``max_age_s`` plus the store's float slack).
    dead_reckoning : bool
        Position + velocity * age where a report exists, else the reported position.
    prev_valid : ndarray of bool, shape (R, S)
        Validity at the previous planner tick.
    age_out : ndarray, shape (R, S)
        Set to: ``max(t - t_position, 0)`` [s] (``inf`` where nothing was received).
    valid_out : ndarray of bool, shape (R, S)
        Set to: ``age <= age_limit_s`` and usable.
    position_out : ndarray, shape (R, S, 3)
        Set to: the track positions [m].
    age_sum_s : ndarray, shape (R,)
        Incremented by the sum of each receiver's valid track ages [s] (numpy's
        ``sum(axis=1)`` of the ages where valid, else 0: its pairwise order, :func:`row_sum`).
    samples : ndarray of int64, shape (R,)
        Incremented by the number of valid tracks of each receiver.

    Returns
    -------
    bool
        Some track valid at the previous tick is not valid now.
    """
    expired = False
    n_rx, n_slots = t_position_s.shape
    counted = np.empty((1, n_slots))  # [s] this receiver's ages where valid, else 0
    for r in range(n_rx):
        count = 0
        for s in range(n_slots):
            d = t_s - t_position_s[r, s]
            age = d if d >= 0.0 else 0.0
            ok = age <= age_limit_s and usable[r, s]
            age_out[r, s] = age
            valid_out[r, s] = ok
            if ok:
                counted[0, s] = age
                count += 1
            else:
                counted[0, s] = 0.0
            if prev_valid[r, s] and not ok:
                expired = True
            if dead_reckoning:
                a = age if has_position[r, s] else 0.0
                for c in range(3):
                    position_out[r, s, c] = position_m[r, s, c] + velocity_mps[r, s, c] * a
            else:
                for c in range(3):
                    position_out[r, s, c] = position_m[r, s, c]
        samples[r] += count
        age_sum_s[r] += row_sum(counted, 0)
    return expired


@njit(cache=True)
def store_fleet_arrays(
    slots: np.ndarray,
    to: BoolArray,
    t_position_new: FloatArray,
    position_new: FloatArray,
    velocity_new: FloatArray,
    t_attitude_new: FloatArray,
    attitude_new: FloatArray,
    has_position: BoolArray,
    t_position_s: FloatArray,
    position_m: FloatArray,
    velocity_mps: FloatArray,
    has_attitude: BoolArray,
    t_attitude_s: FloatArray,
    attitude_rad: FloatArray,
) -> tuple[bool, bool]:
    """Store M decoded datagrams at the receivers that get them, where not older.

    The loop form of :meth:`~atm_dnf.surveillance.report_store.ReportStore.apply_fleet_arrays`
    (each (receiver, slot) at most once, so the order of the stores is irrelevant).

    Parameters
    ----------
    slots : ndarray of int64, shape (M,)
        Fleet slot of each datagram's sender.
    to : ndarray of bool, shape (M, R)
        ``[m, r]``: receiver r stores datagram m.
    t_position_new, t_attitude_new : ndarray, shape (M,)
        Measurement times of the datagrams' position and attitude [s].
    position_new, velocity_new, attitude_new : ndarray, shape (M, 3)
        What they say: NED position [m], velocity [m/s], (bank, elevation, azimuth) [rad].
    has_position, t_position_s, position_m, velocity_mps : ndarray, shapes (R, S), (R, S, 3)
        The store's position reports (updated in place).
    has_attitude, t_attitude_s, attitude_rad : ndarray, shapes (R, S), (R, S, 3)
        The store's attitude reports (updated in place).

    Returns
    -------
    (bool, bool)
        Some position report was stored; some attitude report was stored.
    """
    stored_position = False
    stored_attitude = False
    n_datagrams, n_rx = to.shape
    for m in range(n_datagrams):
        k = slots[m]
        for r in range(n_rx):
            if not to[m, r]:
                continue
            if t_position_new[m] >= t_position_s[r, k]:
                stored_position = True
                has_position[r, k] = True
                t_position_s[r, k] = t_position_new[m]
                for c in range(3):
                    position_m[r, k, c] = position_new[m, c]
                    velocity_mps[r, k, c] = velocity_new[m, c]
            if t_attitude_new[m] >= t_attitude_s[r, k]:
                stored_attitude = True
                has_attitude[r, k] = True
                t_attitude_s[r, k] = t_attitude_new[m]
                for c in range(3):
                    attitude_rad[r, k, c] = attitude_new[m, c]
    return stored_position, stored_attitude


@njit(cache=True)
def derived_directions(
    velocity_mps: FloatArray,
    attitude_rad: FloatArray,
    has_attitude: BoolArray,
    speed_out: FloatArray,
    backwards_out: BoolArray,
    direction_out: FloatArray,
    horizontal_out: FloatArray,
    up_out: FloatArray,
) -> None:
    """First pass of :meth:`~atm_dnf.surveillance.report_store.ReportStore.derived`, (R, S).

    Parameters
    ----------
    velocity_mps, attitude_rad : ndarray, shape (R, S, 3)
        Reported velocity [m/s] and (bank, elevation, azimuth) [rad].
    has_attitude : ndarray of bool, shape (R, S)
    speed_out : ndarray, shape (R, S)
        Set to: ``|v|`` [m/s] (``sqrt((vx vx + vy vy) + vz vz)``, numpy's reduce).
    backwards_out : ndarray of bool, shape (R, S)
        Set to: the attitude's forward axis points against a non-zero v.
    direction_out : ndarray, shape (R, S, 3)
        Set to: v, or -v where backwards.
    horizontal_out, up_out : ndarray, shape (R, S)
        Set to: ``hypot(d_n, d_e)`` and ``-d_d`` of that direction (the caller's
        ``arctan2`` arguments).
    """
    n_rx, n_slots = has_attitude.shape
    for r in range(n_rx):
        for s in range(n_slots):
            v0, v1, v2 = velocity_mps[r, s, 0], velocity_mps[r, s, 1], velocity_mps[r, s, 2]
            speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            el, az = attitude_rad[r, s, 1], attitude_rad[r, s, 2]
            ce = math.cos(el)
            along = math.cos(az) * ce * v0 + math.sin(az) * ce * v1 + -math.sin(el) * v2
            back = has_attitude[r, s] and speed > 0.0 and along < 0.0
            if back:
                v0, v1, v2 = -v0, -v1, -v2
            speed_out[r, s] = speed
            backwards_out[r, s] = back
            direction_out[r, s, 0] = v0
            direction_out[r, s, 1] = v1
            direction_out[r, s, 2] = v2
            horizontal_out[r, s] = math.hypot(v0, v1)
            up_out[r, s] = -v2


@njit(cache=True)
def derived_tracks(
    speed: FloatArray,
    backwards: BoolArray,
    elevation: FloatArray,
    azimuth: FloatArray,
    attitude_rad: FloatArray,
    has_attitude: BoolArray,
    orientation_out: FloatArray,
    signed_speed_out: FloatArray,
    velocity_out: FloatArray,
) -> None:
    """Second pass of ``ReportStore.derived``: angles, signed speed and velocity, (R, S).

    Parameters
    ----------
    speed, elevation, azimuth : ndarray, shape (R, S)
        ``|v|`` and the angles of the direction (``arctan2`` of the first pass's outputs).
    backwards, has_attitude : ndarray of bool, shape (R, S)
    attitude_rad : ndarray, shape (R, S, 3)
    orientation_out : ndarray, shape (R, S, 3)
        Set to: (bank, elevation, azimuth) [rad]; the attitude's angles where v = 0.
    signed_speed_out : ndarray, shape (R, S)
        Set to: ``-|v|`` where backwards, else ``|v|`` [m/s].
    velocity_out : ndarray, shape (R, S, 3)
        Set to: ``signed_speed * J(elevation, azimuth)`` [m/s].
    """
    n_rx, n_slots = speed.shape
    for r in range(n_rx):
        for s in range(n_slots):
            has = has_attitude[r, s]
            el, az = elevation[r, s], azimuth[r, s]
            if speed[r, s] == 0.0:
                el = attitude_rad[r, s, 1] if has else 0.0
                az = attitude_rad[r, s, 2] if has else 0.0
            orientation_out[r, s, 0] = attitude_rad[r, s, 0] if has else 0.0
            orientation_out[r, s, 1] = el
            orientation_out[r, s, 2] = az
            signed = -speed[r, s] if backwards[r, s] else speed[r, s]
            signed_speed_out[r, s] = signed
            ce = math.cos(el)
            velocity_out[r, s, 0] = signed * (math.cos(az) * ce)
            velocity_out[r, s, 1] = signed * (math.sin(az) * ce)
            velocity_out[r, s, 2] = signed * -math.sin(el)
