"""Scalar building blocks of the autopilot: PID with anti-windup, rate limiter.

Pure Python floats (``math`` only): the autopilot runs once per aircraft per
autopilot tick, and for a handful of aircraft scalar arithmetic is several
times cheaper than numpy calls on length-N arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def clip(value: float, low: float, high: float) -> float:
    """``value`` limited to ``[low, high]``."""
    return low if value < low else high if value > high else value


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi] [rad]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@dataclass(slots=True)
class PID:
    """A PID on a scalar error with conditional-integration anti-windup.

    ``output = feedforward + kp * e + ki * integral(e) - kd * rate``, clipped to
    ``[out_min, out_max]``. The derivative acts on a measured rate (no
    derivative kick on set-point steps). The integrator is frozen whenever the
    output is saturated and the error would drive it further into saturation,
    or while ``|error|`` exceeds ``integration_band`` (so a large transient, e.g.
    rolling into a turn, does not charge it), and it is always bounded by
    ``integral_limit`` (in output units).

    Parameters
    ----------
    kp, ki, kd : float
        Gains [output / error], [output / (error s)], [output / (rate)].
    out_min, out_max : float
        Output limits.
    integral_limit : float
        Bound on ``|ki * integral|`` [output units].
    integration_band : float
        Integrate only while ``|error|`` is below this [error units].
    """

    kp: float
    ki: float
    kd: float
    out_min: float
    out_max: float
    integral_limit: float = math.inf
    integration_band: float = math.inf
    integral: float = 0.0  # ki * integral of the error, [output units]
    saturated: bool = False

    def reset(self, integral: float = 0.0) -> None:
        """Clear the state (optionally preload the integrator, [output units])."""
        self.integral = clip(integral, -self.integral_limit, self.integral_limit)
        self.saturated = False

    def update(
        self, error: float, dt_s: float, rate: float = 0.0, feedforward: float = 0.0
    ) -> float:
        """One controller step.

        Parameters
        ----------
        error : float
            Set point minus measurement.
        dt_s : float
            Time since the last update [s].
        rate : float
            Measured rate of the controlled variable (for the D term).
        feedforward : float
            Added to the output before clipping.
        """
        unclipped = feedforward + self.kp * error + self.integral - self.kd * rate
        candidate = self.integral + self.ki * error * dt_s
        pushing_up = unclipped >= self.out_max and error > 0.0
        pushing_down = unclipped <= self.out_min and error < 0.0
        if not (pushing_up or pushing_down) and abs(error) < self.integration_band:
            self.integral = clip(candidate, -self.integral_limit, self.integral_limit)
        raw = feedforward + self.kp * error + self.integral - self.kd * rate
        out = clip(raw, self.out_min, self.out_max)
        self.saturated = out != raw
        return out


@dataclass(slots=True)
class RateLimiter:
    """Move an output toward its input at no more than ``max_rate`` per second.

    Parameters
    ----------
    max_rate : float
        Rate limit [units/s], > 0.
    value : float
        Current output.
    """

    max_rate: float
    value: float = 0.0
    limited: bool = False

    def update(self, target: float, dt_s: float) -> float:
        """Step toward ``target``; returns the new output."""
        step = self.max_rate * dt_s
        delta = target - self.value
        self.limited = abs(delta) > step
        self.value += clip(delta, -step, step)
        return self.value
