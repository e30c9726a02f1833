"""Measure an airframe's envelope with JSBSim trims (the numbers behind ``aircraft/*.toml``).

Run ``python -m atm_dnf.dynamics.jsbsim_envelope c172p --alt-m 1500 --cruise-mps 50``
to print a ``[measured]`` TOML table. Each number comes from JSBSim's own trim
(``do_simple_trim``, which fails when no throttle in [0, 1] and no elevator
can hold the condition) or from a short open-loop run:

- level-flight speed range: lowest and highest true airspeed that trims level
  with the angle of attack below the stall angle;
- climb and descent angles at cruise and at the highest envelope speed: the
  steepest flight-path angles that still trim (full throttle / idle);
- acceleration at full throttle and deceleration at idle from level cruise
  (mean over the first two seconds);
- throttle per ``sin(gamma)`` at cruise (flight-path feed-forward of the speed loop);
- angle of attack above zero lift at cruise (turn feed-forward of the pitch loop),
  from two level trims at different speeds with lift ``~ (alpha - alpha0) V^2``;
- the altitude range over which level cruise trims.

The profiles then take margins from these (see the comments in each TOML file).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from atm_dnf.dynamics.jsbsim_fdm import (
    JSBSIM_HZ,
    JSBSimAircraft,
    TrimError,
    TrimRequest,
    quiet_jsbsim,
)
from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels
from atm_dnf.units import ft_to_m


@dataclass(frozen=True)
class Airframe:
    """How to load one JSBSim model."""

    model: str
    piston: bool
    retract_gear: bool
    stall_alpha_rad: float


class EnvelopeProbe:
    """Trims one airframe at many conditions (one FDM per trim, from one model copy).

    Parameters
    ----------
    airframe : Airframe
    models : PrivateModels
    lat_deg, lon_deg : float
        Where the trims are made [deg].
    """

    def __init__(
        self,
        airframe: Airframe,
        models: PrivateModels,
        lat_deg: float = 37.62,
        lon_deg: float = -122.38,
    ) -> None:
        self.airframe = airframe
        self.models = models
        self.lat_deg = lat_deg
        self.lon_deg = lon_deg

    def aircraft(self) -> JSBSimAircraft:
        """A fresh FDM of the airframe."""
        a = self.airframe
        return JSBSimAircraft(self.models, a.model, piston=a.piston, retract_gear=a.retract_gear)

    def trim(
        self, alt_m: float, speed_mps: float, gamma_rad: float
    ) -> tuple[JSBSimAircraft, float, float] | None:
        """Trim; returns (aircraft, throttle, alpha) or None when it cannot trim or stalls."""
        ac = self.aircraft()
        try:
            result = ac.trim(
                TrimRequest(self.lat_deg, self.lon_deg, alt_m, speed_mps, 0.0, gamma_rad)
            )
        except TrimError:
            return None
        if result.alpha_rad >= self.airframe.stall_alpha_rad or not 0.0 <= result.throttle <= 1.0:
            return None
        return ac, result.throttle, result.alpha_rad

    def trims(self, alt_m: float, speed_mps: float, gamma_rad: float) -> bool:
        """True if the condition trims below the stall angle."""
        return self.trim(alt_m, speed_mps, gamma_rad) is not None


def bisect_boundary(ok: Callable[[float], bool], good: float, bad: float, tol: float) -> float:
    """The last value from ``good`` toward ``bad`` where ``ok`` holds (``ok(good)`` must hold)."""
    if not ok(good):
        raise ValueError(f"the starting point {good} does not satisfy the condition")
    if ok(bad):
        return bad
    while abs(bad - good) > tol:
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def mean_accel(
    probe: EnvelopeProbe, alt_m: float, speed_mps: float, throttle: float, seconds: float = 2.0
) -> float:
    """Mean d(airspeed)/dt [m/s^2] after setting ``throttle`` from level trim."""
    trimmed = probe.trim(alt_m, speed_mps, 0.0)
    if trimmed is None:
        return math.nan
    ac = trimmed[0]
    v0 = ft_to_m(ac.fdm["velocities/vt-fps"])
    for path in [f"fcs/throttle-cmd-norm[{i}]" for i in range(ac.n_engines)]:
        ac.fdm[path] = throttle
    for _ in range(round(seconds * JSBSIM_HZ)):
        ac.run()
    return (ft_to_m(ac.fdm["velocities/vt-fps"]) - v0) / seconds


def measure(
    airframe: Airframe, alt_m: float, cruise_mps: float, max_mps: float | None = None
) -> dict[str, float]:
    """Every measurement listed in the module docstring, keyed with units."""
    with PrivateModels() as models:
        probe = EnvelopeProbe(airframe, models)
        out: dict[str, float] = {"alt_m": alt_m, "cruise_speed_mps": cruise_mps}
        out["level_min_speed_mps"] = bisect_boundary(
            lambda v: probe.trims(alt_m, v, 0.0), cruise_mps, 0.2 * cruise_mps, 0.25
        )
        out["level_max_speed_mps"] = bisect_boundary(
            lambda v: probe.trims(alt_m, v, 0.0), cruise_mps, 2.5 * cruise_mps, 0.25
        )
        speeds = {"cruise": cruise_mps}
        if max_mps is not None:
            speeds["max"] = max_mps
            out["max_speed_mps"] = max_mps
        for label, v in speeds.items():

            def climbs(g: float, v: float = v) -> bool:
                return probe.trims(alt_m, v, g)

            def descends(g: float, v: float = v) -> bool:
                return probe.trims(alt_m, v, -g)

            climb = bisect_boundary(climbs, 0.0, math.radians(30.0), 1e-3)
            descent = bisect_boundary(descends, 0.0, math.radians(30.0), 1e-3)
            out[f"climb_at_{label}_deg"] = math.degrees(climb)
            out[f"descent_at_{label}_deg"] = math.degrees(descent)
        out["accel_full_throttle_mps2"] = mean_accel(probe, alt_m, cruise_mps, 1.0)
        out["decel_idle_mps2"] = -mean_accel(probe, alt_m, cruise_mps, 0.0)
        d_gamma = math.radians(1.0)
        up = probe.trim(alt_m, cruise_mps, d_gamma)
        down = probe.trim(alt_m, cruise_mps, -d_gamma)
        level = probe.trim(alt_m, cruise_mps, 0.0)
        if up is not None and down is not None and level is not None:
            out["throttle_trim_cruise"] = level[1]
            out["throttle_per_sin_gamma"] = (up[1] - down[1]) / (2.0 * math.sin(d_gamma))
            out["alpha_trim_cruise_deg"] = math.degrees(level[2])
        fast = probe.trim(alt_m, 1.15 * cruise_mps, 0.0)
        if level is not None and fast is not None:
            ratio = (1.0 / 1.15) ** 2
            out["alpha_above_zero_lift_cruise_deg"] = math.degrees(
                (level[2] - fast[2]) / (1.0 - ratio)
            )
        out["max_trim_alt_m"] = bisect_boundary(
            lambda h: probe.trims(h, cruise_mps, 0.0), alt_m, alt_m + 15000.0, 50.0
        )
        out["min_trim_alt_m"] = bisect_boundary(
            lambda h: probe.trims(h, cruise_mps, 0.0), alt_m, 300.0, 50.0
        )
    return out


KNOWN_AIRFRAMES = {
    "c172p": Airframe("c172p", piston=True, retract_gear=False, stall_alpha_rad=0.28),
    "737": Airframe("737", piston=False, retract_gear=True, stall_alpha_rad=0.23),
    "A320": Airframe("A320", piston=False, retract_gear=True, stall_alpha_rad=0.30),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry: print the ``[measured]`` table of one airframe."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", choices=sorted(KNOWN_AIRFRAMES))
    parser.add_argument("--alt-m", type=float, required=True, help="reference altitude [m]")
    parser.add_argument(
        "--cruise-mps", type=float, required=True, help="cruise true airspeed [m/s]"
    )
    parser.add_argument("--max-mps", type=float, default=None, help="envelope maximum speed [m/s]")
    args = parser.parse_args(argv)
    quiet_jsbsim()
    values = measure(KNOWN_AIRFRAMES[args.model], args.alt_m, args.cruise_mps, args.max_mps)
    command = " ".join(sys.argv[1:] if argv is None else argv)
    sys.stdout.write(f"[measured]  # python -m atm_dnf.dynamics.jsbsim_envelope {command}\n")
    for key, value in values.items():
        sys.stdout.write(f"{key} = {value:.4g}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
