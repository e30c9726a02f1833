"""Settings that only some kinds use: which, and what happens when a file sets them anyway.

Each entry of :data:`USED_ONLY_WITH` names a field and the settings under
which something reads it. A file that gives such a field a value other than
its default while the condition does not hold gets a **warning** on stderr
(never silence, never a refusal): the run is exactly the one the chosen kind
defines, and studies cross kinds on purpose (``runs.models``, a grid over
``surveillance.kind`` or ``planner.resolver``), so an error would forbid
legitimate studies. A value equal to the default is never flagged, so a file
written by :mod:`atm_dnf.scenario.writer` (every field spelled out) is quiet.

The fields of an intruder that its own ``kind`` does not use are **errors**
(:data:`INTRUDER_FIELDS`): one ``[[surveillance.intruders]]`` table then
contradicts itself, and no study varies intruder kinds.
"""

from __future__ import annotations

from dataclasses import dataclass

from atm_dnf.scenario.model import (
    AgentSpec,
    IntruderSpec,
    PlannerParams,
    SimulationSettings,
    SurveillanceSettings,
)


@dataclass(frozen=True)
class Setting:
    """``table.key`` has one of ``values`` (e.g. ``surveillance.kind`` is ``"mavlink"``)."""

    table: str
    key: str
    values: tuple[object, ...]

    def describe(self) -> str:
        """``surveillance.kind = "mavlink"`` (or ``... in ("none", "mvp")``)."""
        shown = [f'"{v}"' if isinstance(v, str) else str(v).lower() for v in self.values]
        if len(shown) == 1:
            return f"{self.table}.{self.key} = {shown[0]}"
        return f"{self.table}.{self.key} = " + " or ".join(shown)


MAVLINK = Setting("surveillance", "kind", ("mavlink",))
JSBSIM = Setting("simulation", "model", ("jsbsim",))
FLYABLE = Setting("simulation", "speed_policy", ("flyable",))
DNF = Setting("planner", "resolver", ("dnf",))
BASELINES = Setting("planner", "resolver", ("none", "mvp"))
MVP = Setting("planner", "resolver", ("mvp",))
RELATIONS = Setting("planner", "collision_form", ("relations",))
SIGNING = Setting("surveillance", "signing", (True,))

_MAVLINK_ONLY = (
    "message", "rate_hz", "latency_s", "jitter_s", "drop_prob", "burst", "position_noise_m",
    "velocity_noise_mps", "range_m", "max_age_s", "dead_reckoning", "signing", "transport",
    "intruders",
)  # fmt: skip
_DNF_ONLY = (
    "collision_form", "k", "eps_nh", "X", "Y", "k_u", "k_z", "eps", "sensing_radius_m",
    "f_form", "workspace_form", "u_bound",
)  # fmt: skip

USED_ONLY_WITH: dict[tuple[type, str], tuple[tuple[Setting, ...], ...]] = {
    # The geodetic origin is read by every kind: it places the NED frame on the Earth for
    # JSBSim and MAVLink's lat/lon, and for the geodetic columns of states.csv and the KML,
    # CZML and BlueSky exports of any run, so it is never an ignored setting.
    (SimulationSettings, "autopilot_hz"): ((JSBSIM,),),
    (SimulationSettings, "autopilot_backend"): ((JSBSIM,),),
    (SimulationSettings, "after_capture"): ((FLYABLE,),),
    (PlannerParams, "capture_radius_m"): ((FLYABLE,),),
    (PlannerParams, "capture_heading_deg"): ((FLYABLE,),),
    **{(PlannerParams, name): ((DNF,),) for name in _DNF_ONLY},
    **{
        (PlannerParams, name): ((DNF, RELATIONS),)
        for name in ("relation_lambda", "relation_h", "max_relation_neighbours")
    },
    (PlannerParams, "cruise_speed"): ((BASELINES,),),
    (PlannerParams, "approach_gain_hz"): ((BASELINES,),),
    **{
        (PlannerParams, name): ((MVP,),)
        for name in (
            "mvp_lookahead_s",
            "mvp_resolution_factor",
            "mvp_rpz_m",
            "mvp_hpz_m",
            "mvp_vertical",
        )
    },
    **{(SurveillanceSettings, name): ((MAVLINK,),) for name in _MAVLINK_ONLY},
    (SurveillanceSettings, "key_passphrase"): ((MAVLINK, SIGNING),),
    (AgentSpec, "aircraft"): ((FLYABLE,), (JSBSIM,)),
}
"""(dataclass, field) -> alternatives, each a set of settings that must all hold for
the field to be read. A field without an entry is used by every kind."""

INTRUDER_FIELDS: dict[str, tuple[str, ...]] = {
    "ghost": ("system_id", "position_m", "velocity_mps"),
    "false_position": ("target", "offset_m"),
}
"""Intruder kind -> the fields only that kind reads (``start_s`` and ``rate_hz``: both)."""

ALL_INTRUDER_FIELDS = tuple(f for names in INTRUDER_FIELDS.values() for f in names)
assert all(hasattr(IntruderSpec("ghost"), name) for name in ALL_INTRUDER_FIELDS)
