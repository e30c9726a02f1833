"""Two-aircraft encounters built around their closest point of approach (CPA).

The two legs pass the CPA at the same instant ``t_cpa_s``: at that instant
the intruder (A2) is ``miss_horizontal_m`` to the side of the ownship (A1),
perpendicular to the horizontal relative velocity, and ``miss_vertical_m``
above it (positive = intruder higher). The CPA midpoint is the workspace
centre. Both legs then fly on for the "fill" time, the longest time for
which all starts and goals stay inside the usable workspace; with
``t_cpa_s = None`` they also start at the fill time (the paper's layout:
starts near the boundary facing inward, goals across the centre).

Kinds: ``head_on``, ``crossing``, ``overtaking``, ``vertical`` (fixed
geometry, a random overall heading unless ``heading_deg`` is given) and
``random_pairwise`` (every quantity drawn from a range).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from atm_dnf.generators.common import (
    CommonParams,
    GeometryError,
    Leg,
    check_legs,
    fill_time_s,
    velocity,
)
from atm_dnf.state import FloatArray
from atm_dnf.validation.rules import Rule

_POSITIVE = Rule(low=0, low_open=True)
_RANGE = Rule(ordered=True)
_POSITIVE_RANGE = Rule(low=0, low_open=True, ordered=True)


@dataclass(frozen=True)
class PairParams:
    """Geometry of a fixed pairwise encounter.

    Attributes
    ----------
    angle_deg : float or None
        Intruder track minus ownship track [deg]; None = the kind's default
        (head_on 180, crossing 90, overtaking 0, vertical 90).
    heading_deg : float or None
        Ownship track [deg]; None = uniform random per encounter.
    speed_ratio : float or None
        Intruder speed / ownship speed; None = 1 (overtaking: 0.5, the
        intruder is the slower aircraft ahead).
    vertical_rate_mps : float or None
        Intruder vertical speed [m/s], positive climbing (``vertical`` kind;
        None = 0.2 x the nominal speed); the ownship is level.
    miss_horizontal_m, miss_vertical_m : float
        Miss distances at the CPA [m].
    t_cpa_s : float or None
        Time to the CPA [s]; None = the fill time.
    """

    angle_deg: float | None = None
    heading_deg: float | None = None
    speed_ratio: float | None = None
    vertical_rate_mps: float | None = None
    miss_horizontal_m: float = 0.0
    miss_vertical_m: float = 0.0
    t_cpa_s: float | None = None

    RULES: ClassVar[Mapping[str, Rule]] = {"speed_ratio": _POSITIVE, "t_cpa_s": _POSITIVE}
    """Bounds of each field."""


DEFAULT_ANGLE_DEG = {"head_on": 180.0, "crossing": 90.0, "overtaking": 0.0, "vertical": 90.0}


def pair_legs(
    v1_mps: FloatArray,
    v2_mps: FloatArray,
    miss_horizontal_m: float,
    miss_vertical_m: float,
    t_cpa_s: float | None,
    common: CommonParams,
) -> tuple[list[Leg], float]:
    """The two legs of an encounter and the time to CPA actually used [s].

    Parameters
    ----------
    v1_mps, v2_mps : ndarray, shape (3,)
        Ownship and intruder velocities, NED [m/s].
    miss_horizontal_m : float
        Signed horizontal miss distance [m] (sign: side of the intruder).
    miss_vertical_m : float
        Intruder height above the ownship at the CPA [m].
    t_cpa_s : float or None
        Time to CPA [s]; None = the fill time.
    common : CommonParams

    Raises
    ------
    GeometryError
        If ``t_cpa_s`` exceeds the fill time of this geometry.
    """
    v1 = np.asarray(v1_mps, dtype=float)
    v2 = np.asarray(v2_mps, dtype=float)
    rel = (v2 - v1)[:2]
    if np.linalg.norm(rel) < 1e-12 * max(1.0, float(np.linalg.norm(v1))):
        rel = v1[:2]  # parallel tracks at equal speed: "side" is across the track
    side = np.array([-rel[1], rel[0], 0.0]) / float(np.linalg.norm(rel))
    miss = miss_horizontal_m * side + np.array([0.0, 0.0, -miss_vertical_m])
    points = np.array([-0.5 * miss, 0.5 * miss])
    t_fill = fill_time_s(points, np.array([v1, v2]), common.usable_radius_m())
    if t_cpa_s is None:
        t_cpa = t_fill
    elif t_cpa_s > t_fill * (1.0 + 1e-12):
        raise GeometryError(
            f"t_cpa_s: expected at most {t_fill:.6g} s for this geometry, got {t_cpa_s!r}"
        )
    else:
        t_cpa = t_cpa_s
    legs = [Leg.through(points[0], v1, t_cpa, t_fill), Leg.through(points[1], v2, t_cpa, t_fill)]
    return legs, t_cpa


def fixed_pair(
    kind: str, rng: np.random.Generator, params: PairParams, common: CommonParams
) -> tuple[list[Leg], dict[str, float]]:
    """Legs and geometry record of a ``head_on`` / ``crossing`` / ``overtaking`` / ``vertical``."""
    speed = common.nominal_speed_mps()
    angle = DEFAULT_ANGLE_DEG[kind] if params.angle_deg is None else params.angle_deg
    heading = float(rng.uniform(0.0, 360.0)) if params.heading_deg is None else params.heading_deg
    ratio = params.speed_ratio
    if ratio is None:
        ratio = 0.5 if kind == "overtaking" else 1.0
    climb = 0.0
    if kind == "vertical":
        climb = 0.2 * speed if params.vertical_rate_mps is None else params.vertical_rate_mps
    psi1 = math.radians(heading)
    psi2 = math.radians(heading + angle)
    if kind == "overtaking":
        # the ownship (A1) is the faster aircraft, coming from behind
        v1 = velocity(speed, psi1)
        v2 = velocity(speed * ratio, psi2)
    else:
        v1 = velocity(speed, psi1)
        v2 = velocity(speed * ratio, psi2, climb)
    legs, t_cpa = pair_legs(
        v1, v2, params.miss_horizontal_m, params.miss_vertical_m, params.t_cpa_s, common
    )
    geometry = {
        "relative_bearing_deg": angle,
        "heading_deg": heading,
        "speed_ratio": ratio,
        "vertical_rate_mps": climb,
        "closing_speed_mps": float(np.linalg.norm((v2 - v1)[:2])),
        "miss_horizontal_m": params.miss_horizontal_m,
        "miss_vertical_m": params.miss_vertical_m,
        "t_cpa_s": t_cpa,
    }
    return legs, geometry


@dataclass(frozen=True)
class RandomPairParams:
    """Distributions of a random pairwise encounter (uniform on each ``[lo, hi]``).

    Attributes
    ----------
    relative_bearing_deg : [lo, hi]
        Angle of the intruder's track from the ownship's [deg] (0 = same
        direction, 180 = head-on); the side (left/right) is drawn at random.
    closing_speed_mps : [lo, hi] or None
        Horizontal relative speed [m/s]; None = [0.5, 2] x nominal speed.
    horizontal_speed_mps : [lo, hi] or None
        Horizontal speed of each aircraft [m/s]; None = [0.8, 1.2] x nominal.
        The intruder's speed follows from the bearing and the closing speed;
        draws outside this range are rejected.
    vertical_rate_mps : [lo, hi] or None
        Vertical speed of each aircraft [m/s], positive climbing; None =
        [-0.1, 0.1] x nominal speed.
    t_cpa_s : [lo, hi] or None
        Time to the CPA [s]; None = [0.6, 1] x the fill time of the drawn
        geometry. Draws longer than the fill time are rejected.
    miss_horizontal_m : [lo, hi] or None
        Horizontal miss distance [m], side at random; None = [0, 1.5] x clearance.
    miss_vertical_m : [lo, hi] or None
        Vertical miss distance [m] (intruder above when positive); None =
        [-1, 1] x clearance.
    heading_deg : [lo, hi]
        Ownship track [deg].
    max_tries : int
        Rejection-sampling budget per encounter.
    """

    relative_bearing_deg: tuple[float, float] = (0.0, 180.0)
    closing_speed_mps: tuple[float, float] | None = None
    horizontal_speed_mps: tuple[float, float] | None = None
    vertical_rate_mps: tuple[float, float] | None = None
    t_cpa_s: tuple[float, float] | None = None
    miss_horizontal_m: tuple[float, float] | None = None
    miss_vertical_m: tuple[float, float] | None = None
    heading_deg: tuple[float, float] = (0.0, 360.0)
    max_tries: int = 1000

    RULES: ClassVar[Mapping[str, Rule]] = {
        "relative_bearing_deg": _RANGE,
        "closing_speed_mps": _POSITIVE_RANGE,
        "horizontal_speed_mps": _POSITIVE_RANGE,
        "vertical_rate_mps": _RANGE,
        "t_cpa_s": _POSITIVE_RANGE,
        "miss_horizontal_m": _RANGE,
        "miss_vertical_m": _RANGE,
        "heading_deg": _RANGE,
        "max_tries": Rule(low=1),
    }
    """Bounds of each field: ranges ``[lo, hi]`` with ``lo <= hi``."""


def random_pair(
    rng: np.random.Generator, params: RandomPairParams, common: CommonParams
) -> tuple[list[Leg], dict[str, float]]:
    """Draw one random pairwise encounter (rejection sampling).

    Raises
    ------
    GeometryError
        If no draw within ``max_tries`` satisfies every constraint.
    """
    nominal = common.nominal_speed_mps()
    clearance = 2.0 * common.agent_radius_m()
    speed = params.horizontal_speed_mps or (0.8 * nominal, 1.2 * nominal)
    closing = params.closing_speed_mps or (0.5 * nominal, 2.0 * nominal)
    vrate = params.vertical_rate_mps or (-0.1 * nominal, 0.1 * nominal)
    miss_h = params.miss_horizontal_m or (0.0, 1.5 * clearance)
    miss_v = params.miss_vertical_m or (-clearance, clearance)
    last = "no draw"
    for _ in range(params.max_tries):
        heading = rng.uniform(*params.heading_deg)
        bearing = rng.uniform(*params.relative_bearing_deg) * rng.choice((-1.0, 1.0))
        s1 = rng.uniform(*speed)
        vc = rng.uniform(*closing)
        vz1, vz2 = rng.uniform(*vrate, size=2)
        mh = rng.uniform(*miss_h) * rng.choice((-1.0, 1.0))
        mv = rng.uniform(*miss_v)
        frac = rng.uniform(0.6, 1.0)
        t_abs = rng.uniform(*params.t_cpa_s) if params.t_cpa_s is not None else None
        s2 = _intruder_speed(s1, math.radians(bearing), vc, speed, rng)
        if s2 is None:
            last = "no intruder speed in horizontal_speed_mps gives the drawn closing speed"
            continue
        v1 = velocity(s1, math.radians(heading), vz1)
        v2 = velocity(s2, math.radians(heading + bearing), vz2)
        try:
            _, t_fill = pair_legs(v1, v2, mh, mv, None, common)
            t_cpa = t_abs if t_abs is not None else frac * t_fill
            legs, t_cpa = pair_legs(v1, v2, mh, mv, t_cpa, common)
            check_legs(legs, common)
        except GeometryError as err:
            last = str(err)
            continue
        geometry = {
            "relative_bearing_deg": float(bearing),
            "heading_deg": float(heading),
            "closing_speed_mps": float(vc),
            "speed_own_mps": float(s1),
            "speed_intruder_mps": float(s2),
            "vertical_rate_own_mps": float(vz1),
            "vertical_rate_intruder_mps": float(vz2),
            "miss_horizontal_m": float(mh),
            "miss_vertical_m": float(mv),
            "t_cpa_s": float(t_cpa),
        }
        return legs, geometry
    raise GeometryError(
        f"no encounter satisfied the constraints in {params.max_tries} draws ({last})"
    )


def _intruder_speed(
    s1: float,
    bearing_rad: float,
    closing: float,
    bounds: tuple[float, float],
    rng: np.random.Generator,
) -> float | None:
    """Intruder horizontal speed with ``|v2 - v1| = closing`` inside ``bounds``, or None.

    Solves ``s2^2 - 2 s1 s2 cos(b) + s1^2 - closing^2 = 0``.
    """
    disc = closing**2 - (s1 * math.sin(bearing_rad)) ** 2
    if disc < 0:
        return None
    base = s1 * math.cos(bearing_rad)
    roots = [
        s for s in (base + math.sqrt(disc), base - math.sqrt(disc)) if bounds[0] <= s <= bounds[1]
    ]
    if not roots:
        return None
    return float(roots[0] if len(roots) == 1 else rng.choice(roots))
