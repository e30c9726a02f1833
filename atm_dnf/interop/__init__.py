"""Interoperability: BlueSky scenario files in and out, Google Earth (KML) and Cesium (CZML).

| module | role |
|---|---|
| ``bluesky_units`` | BlueSky's units and ISA atmosphere (feet, flight levels, knots CAS, Mach) |
| ``aircraft_types`` | the documented ICAO type designator -> aircraft profile table |
| ``frames`` | true headings at an aircraft's position <-> azimuths of the scenario's NED frame |
| ``scn_text`` | the ``HH:MM:SS.hh>COMMAND args`` lines of a ``.scn`` file; BlueSky's value syntax |
| ``output`` | writing a file without overwriting one atm-dnf did not make |
| ``bluesky_import`` | a ``.scn`` file -> :class:`~atm_dnf.scenario.model.Scenario` |
| ``bluesky_export`` | a Scenario -> ``.scn`` text |
| ``bluesky_load`` | load a ``.scn`` into the real BlueSky, headless (optional extra ``bluesky``) |
| ``run_tracks`` | a run folder -> geodetic tracks, goals and loss-of-separation intervals |
| ``kml``, ``czml`` | Google Earth and Cesium files from those tracks |
"""
