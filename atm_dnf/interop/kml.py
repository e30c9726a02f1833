"""Google Earth KML of a run: a time-stamped ``gx:Track`` per aircraft, the goals, the losses.

Written with the standard library's ``xml.etree.ElementTree`` (simplekml, the
KML library on the package index, has had no release since 2021, and the
file needs only four element kinds). Layout::

    Document
      Folder "Tracks":  Placemark per aircraft, gx:Track (altitudeMode absolute,
                        one <when> per logged sample, then as many <gx:coord>)
      Folder "Goals":   Placemark per aircraft, Point at the goal
      Folder "Loss of separation": Placemark per interval, TimeSpan and a
                        MultiGeometry with both aircraft's track segments, red

Times are ISO 8601 on the epoch :data:`atm_dnf.interop.run_tracks.EPOCH`; the
document's description names the geodetic origin and that epoch.
"""

from __future__ import annotations

import datetime as dt
import xml.etree.ElementTree as ET

import numpy as np

from atm_dnf.interop.run_tracks import EPOCH, RunTracks, Track

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
MARKER = "Written by atm-dnf export"

_EPOCH = dt.datetime.fromisoformat(EPOCH.replace("Z", "+00:00"))
_COLOURS = ("ff00ffff", "ffff8000", "ff00ff00", "ffff00ff", "ff0080ff", "ffffff00")  # aabbggrr


def iso_time(t_s: float) -> str:
    """ISO 8601 UTC time of ``t_s`` seconds after the epoch (millisecond resolution)."""
    stamp = _EPOCH + dt.timedelta(seconds=round(float(t_s), 3))
    return stamp.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def _sub(parent: ET.Element, tag: str, text: str | None = None, ns: str = KML_NS) -> ET.Element:
    element = ET.SubElement(parent, f"{{{ns}}}{tag}")
    if text is not None:
        element.text = text
    return element


def _style(doc: ET.Element, style_id: str, colour: str, width: str, icon: bool) -> None:
    style = _sub(doc, "Style")
    style.set("id", style_id)
    line = _sub(style, "LineStyle")
    _sub(line, "color", colour)
    _sub(line, "width", width)
    if icon:
        icon_style = _sub(style, "IconStyle")
        _sub(icon_style, "color", colour)


def _segment(track: Track, t_start: float, t_end: float) -> list[str]:
    """Coordinates of ``track`` from t_start to t_end, one sample wider on each side."""
    idx = np.flatnonzero((track.t_s >= t_start) & (track.t_s <= t_end))
    if len(idx) == 0:
        return []
    lo, hi = max(int(idx[0]) - 1, 0), min(int(idx[-1]) + 1, len(track.t_s) - 1)
    return [
        f"{track.lon_deg[k]:.8f},{track.lat_deg[k]:.8f},{track.alt_m[k]:.3f}"
        for k in range(lo, hi + 1)
    ]


def run_to_kml(run: RunTracks, source: str) -> str:
    """The KML text of a run (see the module docstring)."""
    ET.register_namespace("", KML_NS)
    ET.register_namespace("gx", GX_NS)
    root = ET.Element(f"{{{KML_NS}}}kml")
    doc = _sub(root, "Document")
    _sub(doc, "name", run.name)
    _sub(doc, "description", f"{MARKER} from {source}. {run.origin_text()}")
    for i in range(len(run.tracks)):
        _style(doc, f"track{i}", _COLOURS[i % len(_COLOURS)], "2", icon=True)
    _style(doc, "loss", "ff0000ff", "6", icon=False)
    folder = _sub(doc, "Folder")
    _sub(folder, "name", "Tracks")
    for i, track in enumerate(run.tracks):
        mark = _sub(folder, "Placemark")
        _sub(mark, "name", track.agent)
        _sub(mark, "styleUrl", f"#track{i}")
        gx_track = _sub(mark, "Track", ns=GX_NS)
        _sub(gx_track, "altitudeMode", "absolute")
        for t in track.t_s:
            _sub(gx_track, "when", iso_time(t))
        for lat, lon, alt in zip(track.lat_deg, track.lon_deg, track.alt_m, strict=True):
            _sub(gx_track, "coord", f"{lon:.8f} {lat:.8f} {alt:.3f}", ns=GX_NS)
    folder = _sub(doc, "Folder")
    _sub(folder, "name", "Goals")
    for i, goal in enumerate(run.goals):
        mark = _sub(folder, "Placemark")
        _sub(mark, "name", f"{goal.agent} goal")
        _sub(mark, "styleUrl", f"#track{i}")
        point = _sub(mark, "Point")
        _sub(point, "altitudeMode", "absolute")
        _sub(point, "coordinates", f"{goal.lon_deg:.8f},{goal.lat_deg:.8f},{goal.alt_m:.3f}")
    folder = _sub(doc, "Folder")
    _sub(folder, "name", "Loss of separation")
    by_agent = {t.agent: t for t in run.tracks}
    for loss in run.losses:
        mark = _sub(folder, "Placemark")
        _sub(mark, "name", f"{loss.agent_a}-{loss.agent_b} loss of separation")
        _sub(
            mark,
            "description",
            f"{loss.t_start_s:g}-{loss.t_end_s:g} s: closest {loss.min_distance_m:.1f} m, "
            f"clearance {loss.clearance_m:.1f} m",
        )
        span = _sub(mark, "TimeSpan")
        _sub(span, "begin", iso_time(loss.t_start_s))
        _sub(span, "end", iso_time(loss.t_end_s))
        _sub(mark, "styleUrl", "#loss")
        geometry = _sub(mark, "MultiGeometry")
        for agent in (loss.agent_a, loss.agent_b):
            coords = _segment(by_agent[agent], loss.t_start_s, loss.t_end_s)
            if len(coords) >= 2:
                line = _sub(geometry, "LineString")
                _sub(line, "altitudeMode", "absolute")
                _sub(line, "coordinates", " ".join(coords))
    ET.indent(root)
    body = ET.tostring(root, encoding="unicode")
    return f'<?xml version="1.0" encoding="UTF-8"?>\n<!-- {MARKER} -->\n{body}\n'
