"""Shared part of every encounter generator: world scale, legs, and the Scenario they make.

An encounter is a set of straight, constant-velocity **legs**, one per
aircraft: a start position, a velocity and a flight time. The generators
choose the legs (usually through the closest point of approach, CPA); this
module turns them into a :class:`~atm_dnf.scenario.model.Scenario` and checks
that every start and goal centre lies inside the workspace with a margin and
that no two starts (and no two goals) are closer than a multiple of their
clearance.

World scales. ``world_radius_m = 1`` with ``speed_policy = "paper"`` is the
paper's workspace (speeds in world radii per second); a large radius with
``speed_policy = "flyable"`` and an aircraft profile is an airspace in
metres. Every default that depends on the scale is a fraction of the world
radius or of the nominal speed, so one set of defaults serves both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from atm_dnf.errors import InputError
from atm_dnf.profiles import JSBSIM_HZ, load_profile
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.state import FloatArray
from atm_dnf.validation.rules import Rule

PAPER_SPEED_FRACTION = 0.5
"""[world radii / s] default nominal speed under the paper policy."""

DEFAULT_RADIUS_FRACTION = 0.05
"""Default protected radius as a fraction of the world radius (the paper's 0.05)."""


_POSITIVE = Rule(low=0, low_open=True)


class GeometryError(ValueError):
    """The requested encounter does not fit the workspace (or overlaps itself)."""


@dataclass(frozen=True)
class CommonParams:
    """Parameters every generator accepts.

    Attributes
    ----------
    world_radius_m : float
        Workspace radius [m] (1.0 = the paper's world).
    speed_policy : str
        ``"paper"`` or ``"flyable"``.
    model : str
        ``"kinematic"`` or ``"jsbsim"``.
    aircraft : str
        Aircraft profile name (required by ``flyable`` and ``jsbsim``); ``""`` = none.
    radius_m : float or None
        Protected radius of every aircraft [m]; None = 0.05 world radii.
    speed_mps : float or None
        Nominal speed [m/s]; None = 0.5 world radii per second (paper policy)
        or the profile's cruise speed (flyable).
    margin : float
        Fraction of the world radius kept clear inside the boundary: every
        start and goal centre satisfies ``|p| <= (1 - margin) R - r``.
    min_spacing : float
        Starts (and goals) are at least ``min_spacing`` times the pair
        clearance ``r_a + r_b`` apart.
    duration_factor : float
        ``duration_s`` = this times the longest straight flight time.
    duration_s : float or None
        Overrides ``duration_factor`` [s].
    physics_hz, planner_hz, log_hz : int or None
        Rates [Hz]; None = the scenario defaults of
        :class:`~atm_dnf.scenario.model.SimulationSettings` (1000 / 1000 / 50,
        paper) or 120 / 20 / 10 (flyable).
    name : str
        Scenario name prefix; ``""`` = the generator kind.
    """

    world_radius_m: float = 1.0
    speed_policy: str = "paper"
    model: str = "kinematic"
    aircraft: str = ""
    radius_m: float | None = None
    speed_mps: float | None = None
    margin: float = 0.1
    min_spacing: float = 2.0
    duration_factor: float = 1.5
    duration_s: float | None = None
    physics_hz: int | None = None
    planner_hz: int | None = None
    log_hz: int | None = None
    name: str = ""

    RULES: ClassVar[Mapping[str, Rule]] = {
        "world_radius_m": _POSITIVE,
        "speed_policy": Rule(choices=("paper", "flyable")),
        "model": Rule(choices=("kinematic", "jsbsim")),
        "radius_m": _POSITIVE,
        "speed_mps": _POSITIVE,
        "margin": Rule(low=0, high=1, high_open=True),
        "min_spacing": Rule(low=1),
        "duration_factor": _POSITIVE,
        "duration_s": _POSITIVE,
        "physics_hz": Rule(low=1),
        "planner_hz": Rule(low=1),
        "log_hz": Rule(low=1),
    }
    """Bounds and choices of each field (the relations: :meth:`problems`)."""

    def problems(self) -> list[tuple[str, str, str]]:
        """(key, expected, got) of every invalid combination of fields (empty when fine)."""
        out = []
        if self.model == "jsbsim" and self.speed_policy != "flyable":
            policy = f'"{self.speed_policy}"'
            out.append(("speed_policy", '"flyable" with model = "jsbsim"', policy))
        if (self.speed_policy == "flyable" or self.model == "jsbsim") and not self.aircraft:
            out.append(("aircraft", 'a profile name with speed_policy = "flyable"', '""'))
        elif self.aircraft:
            try:
                load_profile(self.aircraft)
            except InputError as err:
                out += [("aircraft", f'a valid aircraft profile "{self.aircraft}"', line)
                        for line in err.problems]  # fmt: skip
        return out

    @property
    def flyable(self) -> bool:
        """True for the ``flyable`` speed policy."""
        return self.speed_policy == "flyable"

    def agent_radius_m(self) -> float:
        """Protected radius of every aircraft [m]."""
        if self.radius_m is not None:
            return self.radius_m
        return DEFAULT_RADIUS_FRACTION * self.world_radius_m

    def nominal_speed_mps(self) -> float:
        """Nominal speed [m/s] (see ``speed_mps``)."""
        if self.speed_mps is not None:
            return self.speed_mps
        if self.flyable:
            return load_profile(self.aircraft).envelope.cruise_speed_mps
        return PAPER_SPEED_FRACTION * self.world_radius_m

    def usable_radius_m(self) -> float:
        """[m] largest allowed distance of a start or goal centre from the origin."""
        return (1.0 - self.margin) * self.world_radius_m - self.agent_radius_m()

    def rates_hz(self) -> tuple[int, int, int]:
        """(physics, planner, log) rates [Hz]: the scenario defaults, or 120 / 20 / 10 (flyable)."""
        paper = SimulationSettings()
        defaults = (
            (JSBSIM_HZ, 20, 10)
            if self.flyable or self.model == "jsbsim"
            else (paper.physics_hz, paper.planner_hz, paper.log_hz)
        )
        chosen = (self.physics_hz, self.planner_hz, self.log_hz)
        return tuple(d if c is None else c for c, d in zip(chosen, defaults, strict=True))  # type: ignore[return-value]


@dataclass(frozen=True)
class Leg:
    """One aircraft's straight, constant-velocity flight.

    Attributes
    ----------
    start_m : ndarray, shape (3,)
        Start position, NED [m].
    velocity_mps : ndarray, shape (3,)
        Constant velocity, NED [m/s] (non-zero).
    duration_s : float
        Flight time from start to goal [s].
    """

    start_m: FloatArray
    velocity_mps: FloatArray
    duration_s: float

    @property
    def goal_m(self) -> FloatArray:
        """Goal position = start + velocity * duration, NED [m], shape (3,)."""
        return self.start_m + self.velocity_mps * self.duration_s

    @staticmethod
    def through(
        point_m: FloatArray, velocity_mps: FloatArray, t_before_s: float, t_after_s: float
    ) -> Leg:
        """The leg that passes ``point_m`` at ``t_before_s`` and flies on for ``t_after_s``."""
        point = np.asarray(point_m, dtype=float)
        v = np.asarray(velocity_mps, dtype=float)
        return Leg(point - v * t_before_s, v, t_before_s + t_after_s)


def velocity(speed_mps: float, azimuth_rad: float, vertical_rate_mps: float = 0.0) -> FloatArray:
    """NED velocity [m/s], shape (3,), of horizontal speed ``speed_mps`` on track ``azimuth_rad``.

    ``vertical_rate_mps`` is positive climbing (z decreasing).
    """
    return np.array(
        [speed_mps * math.cos(azimuth_rad), speed_mps * math.sin(azimuth_rad), -vertical_rate_mps]
    )


def fill_time_s(points_m: FloatArray, velocities_mps: FloatArray, rho_m: float) -> float:
    """Largest t with every ``|p_k -/+ v_k t| <= rho_m``: legs through p_k filling the workspace.

    Parameters
    ----------
    points_m : ndarray, shape (K, 3)
        Points every leg passes at the same instant [m].
    velocities_mps : ndarray, shape (K, 3)
        Leg velocities [m/s].
    rho_m : float
        Usable radius [m].
    """
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    v = np.asarray(velocities_mps, dtype=float).reshape(-1, 3)
    vv = np.einsum("kd,kd->k", v, v)
    pv = np.abs(np.einsum("kd,kd->k", p, v))
    slack = rho_m**2 - np.einsum("kd,kd->k", p, p)
    if np.any(slack < 0):
        raise GeometryError("the closest-approach points lie outside the usable workspace")
    t = (-pv + np.sqrt(pv**2 + vv * slack)) / vv
    return float(np.min(t))


def direction_angles(v: FloatArray) -> tuple[float, float]:
    """(elevation, azimuth) [rad] of a NED vector (elevation positive climbing)."""
    horizontal = math.hypot(float(v[0]), float(v[1]))
    return math.atan2(-float(v[2]), horizontal), math.atan2(float(v[1]), float(v[0]))


def check_legs(legs: list[Leg], common: CommonParams) -> None:
    """Raise :class:`GeometryError` unless the legs fit the workspace without overlap."""
    rho = common.usable_radius_m()
    r = common.agent_radius_m()
    tol = 1e-9 * common.world_radius_m
    for k, leg in enumerate(legs):
        for what, p in (("start", leg.start_m), ("goal", leg.goal_m)):
            dist = float(np.linalg.norm(p))
            if dist > rho + tol:
                raise GeometryError(
                    f"aircraft {k + 1}: {what} is {dist:.6g} m from the centre, "
                    f"more than the usable {rho:.6g} m (margin {common.margin})"
                )
    spacing = common.min_spacing * 2.0 * r
    for what in ("start", "goal"):
        pts = np.array([leg.start_m if what == "start" else leg.goal_m for leg in legs])
        diff = pts[:, None, :] - pts[None, :, :]
        dist = np.linalg.norm(diff, axis=-1)
        np.fill_diagonal(dist, np.inf)
        if np.min(dist) < spacing - tol:
            a, b = np.unravel_index(int(np.argmin(dist)), dist.shape)
            raise GeometryError(
                f"aircraft {a + 1} and {b + 1}: {what}s are {float(dist[a, b]):.6g} m apart, "
                f"less than {spacing:.6g} m ({common.min_spacing} x clearance)"
            )


def build_scenario(
    kind: str,
    index: int,
    seed: int,
    legs: list[Leg],
    common: CommonParams,
    geometry: dict[str, Any],
    description: str,
) -> Scenario:
    """The scenario flying ``legs``, after :func:`check_legs`.

    Every aircraft starts on its leg's track (bank 0) at its nominal speed and
    has its goal at the leg's end with the leg's direction as goal attitude,
    so that it starts behind its goal (the DNF's requirement ``p_i < 0``).
    """
    check_legs(legs, common)
    r = common.agent_radius_m()
    agents = []
    for k, leg in enumerate(legs):
        el, az = direction_angles(leg.velocity_mps)
        agents.append(
            AgentSpec(
                id=f"A{k + 1}",
                radius_m=r,
                position_m=_round3(leg.start_m),
                attitude_rad=(0.0, el, az),
                goal_m=_round3(leg.goal_m),
                goal_attitude_rad=(el, az),
                aircraft=common.aircraft or None,
                speed_mps=float(np.linalg.norm(leg.velocity_mps)),
            )
        )
    flight = max(leg.duration_s for leg in legs)
    duration = (
        common.duration_s if common.duration_s is not None else common.duration_factor * flight
    )
    physics_hz, planner_hz, log_hz = common.rates_hz()
    duration = math.ceil(duration * log_hz) / log_hz  # a whole number of log periods
    prefix = common.name or kind
    geometry_text = ", ".join(f"{k} = {_fmt(v)}" for k, v in geometry.items())
    return Scenario(
        name=f"{prefix}_s{seed}_{index:04d}",
        description=f"{description} Generated by atm-dnf generate {kind} (seed {seed}, "
        f"index {index}): {geometry_text}.",
        world=World(radius_m=common.world_radius_m),
        simulation=SimulationSettings(
            model=common.model,
            speed_policy=common.speed_policy,
            duration_s=duration,
            physics_hz=physics_hz,
            planner_hz=planner_hz,
            log_hz=log_hz,
            stop_when_all_arrived=common.flyable,
        ),
        planner=PlannerParams(),
        surveillance=SurveillanceSettings(),
        agents=tuple(agents),
    )


def _round3(p: FloatArray) -> tuple[float, float, float]:
    """A position as a 3-tuple of floats rounded to 1e-12 m (stable text in files)."""
    q = np.round(np.asarray(p, dtype=float), 12) + 0.0  # + 0.0 turns -0.0 into 0.0
    return (float(q[0]), float(q[1]), float(q[2]))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
