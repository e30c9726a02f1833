"""Cesium CZML of a run: a document packet, then one packet per aircraft, goal and loss.

Written as plain JSON with the standard library (the packets use five CZML
properties; the tests validate the output with czml3, the maintained CZML
library, so the runtime needs no pydantic). Packets, in order:

- ``document``: name, ``version`` "1.0", the clock over the run, a
  description naming the geodetic origin and the epoch;
- one per aircraft (id = agent id): ``availability`` over its logged
  interval, ``position`` sampled as ``cartographicDegrees``
  ``[t, lon, lat, h, ...]`` (t in seconds after the packet's ``epoch``,
  linear interpolation), a ``point`` and a ``path``;
- one per goal (``goal/ID``): a fixed ``cartographicDegrees`` position and a point;
- two per loss of separation (``loss/K/ID``, one per aircraft): ``availability``
  over the interval and a red ``polyline`` along that aircraft's track segment.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from atm_dnf.interop.kml import MARKER, iso_time
from atm_dnf.interop.run_tracks import RunTracks, Track

_COLOURS = ((255, 255, 0), (0, 128, 255), (0, 255, 0), (255, 0, 255), (255, 128, 0), (0, 255, 255))


def _colour(rgb: tuple[int, int, int]) -> dict[str, Any]:
    return {"solidColor": {"color": {"rgba": [*rgb, 255]}}}


def _interval(t_start: float, t_end: float) -> str:
    return f"{iso_time(t_start)}/{iso_time(t_end)}"


def _samples(track: Track) -> list[float]:
    out: list[float] = []
    for t, lat, lon, alt in zip(track.t_s, track.lat_deg, track.lon_deg, track.alt_m, strict=True):
        out += [
            round(float(t), 3),
            round(float(lon), 8),
            round(float(lat), 8),
            round(float(alt), 3),
        ]
    return out


def _segment(track: Track, t_start: float, t_end: float) -> list[float]:
    idx = np.flatnonzero((track.t_s >= t_start) & (track.t_s <= t_end))
    if len(idx) == 0:
        return []
    lo, hi = max(int(idx[0]) - 1, 0), min(int(idx[-1]) + 1, len(track.t_s) - 1)
    out: list[float] = []
    for k in range(lo, hi + 1):
        out += [float(track.lon_deg[k]), float(track.lat_deg[k]), float(track.alt_m[k])]
    return out


def run_to_czml_packets(run: RunTracks, source: str) -> list[dict[str, Any]]:
    """The CZML packet list of a run (see the module docstring)."""
    spans = [(float(t.t_s[0]), float(t.t_s[-1])) for t in run.tracks if len(t.t_s)]
    t_first = min((s for s, _ in spans), default=0.0)
    t_last = max((e for _, e in spans), default=0.0)
    packets: list[dict[str, Any]] = [
        {
            "id": "document",
            "name": f"{run.name} ({MARKER} from {source})",
            "version": "1.0",
            "description": run.origin_text(),
            "clock": {
                "interval": _interval(t_first, t_last),
                "currentTime": iso_time(t_first),
                "multiplier": 10,
                "range": "LOOP_STOP",
                "step": "SYSTEM_CLOCK_MULTIPLIER",
            },
        }
    ]
    for i, track in enumerate(run.tracks):
        if len(track.t_s) == 0:
            continue
        rgb = _COLOURS[i % len(_COLOURS)]
        packets.append(
            {
                "id": track.agent,
                "name": track.agent,
                "availability": _interval(float(track.t_s[0]), float(track.t_s[-1])),
                "position": {
                    "epoch": iso_time(0.0),
                    "interpolationAlgorithm": "LINEAR",
                    "interpolationDegree": 1,
                    "cartographicDegrees": _samples(track),
                },
                "point": {"pixelSize": 8, "color": {"rgba": [*rgb, 255]}},
                "path": {"material": _colour(rgb), "width": 2, "leadTime": 0},
            }
        )
    for i, goal in enumerate(run.goals):
        rgb = _COLOURS[i % len(_COLOURS)]
        packets.append(
            {
                "id": f"goal/{goal.agent}",
                "name": f"{goal.agent} goal",
                "position": {
                    "cartographicDegrees": [
                        round(goal.lon_deg, 8),
                        round(goal.lat_deg, 8),
                        round(goal.alt_m, 3),
                    ]
                },
                "point": {"pixelSize": 12, "color": {"rgba": [*rgb, 128]}},
            }
        )
    by_agent = {t.agent: t for t in run.tracks}
    for k, loss in enumerate(run.losses):
        for agent in (loss.agent_a, loss.agent_b):
            packets.append(
                {
                    "id": f"loss/{k}/{agent}",
                    "name": f"{loss.agent_a}-{loss.agent_b} loss of separation ({agent})",
                    "description": f"closest {loss.min_distance_m:.1f} m, clearance "
                    f"{loss.clearance_m:.1f} m",
                    "availability": _interval(loss.t_start_s, loss.t_end_s),
                    "polyline": {
                        "positions": {
                            "cartographicDegrees": _segment(
                                by_agent[agent], loss.t_start_s, loss.t_end_s
                            )
                        },
                        "material": _colour((255, 0, 0)),
                        "width": 6,
                    },
                }
            )
    return packets


def run_to_czml(run: RunTracks, source: str) -> str:
    """The CZML text (a JSON array of packets) of a run."""
    return json.dumps(run_to_czml_packets(run, source), indent=1) + "\n"
