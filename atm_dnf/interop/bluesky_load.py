"""Load a ``.scn`` file into the real BlueSky, headless, and report its traffic as JSON.

Needs the optional extra ``bluesky`` (``pip install atm-dnf[bluesky]``, which
pins ``bluesky-simulator==1.1.1``). BlueSky keeps its state in module globals,
so run this in a process of its own::

    python -m atm_dnf.interop.bluesky_load FILE.scn... --workdir DIR [--seconds S]

It starts BlueSky as a detached simulation node (``bluesky.init(mode="sim",
detached=True)``: no GUI, no network), opens the file with BlueSky's own
``IC`` command, processes the time-zero commands without advancing the
traffic (or flies ``S`` seconds), and prints a JSON list, one object per file: per aircraft
``id, type, lat_deg, lon_deg, alt_m, hdg_deg, tas_mps, cas_mps, selalt_m``,
the route waypoints, the simulated time and every message BlueSky echoed (its
syntax errors). BlueSky's own chatter goes to stderr. ``DIR`` receives
BlueSky's settings file, navigation cache and output folders.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any


def load_in_bluesky(files: list[Path], workdir: Path, seconds: float = 0.0) -> list[dict[str, Any]]:
    """Open each file in turn in BlueSky (this process); one report per file (module docstring)."""
    import bluesky as bs
    from bluesky.stack import simstack

    workdir.mkdir(parents=True, exist_ok=True)
    bs.init(mode="sim", detached=True, workdir=str(workdir))
    echoes: list[str] = []
    original_send = bs.net.send

    def send(topic: Any, data: Any = "", to_group: Any = b"") -> None:
        if topic == "ECHO" and isinstance(data, dict):
            echoes.append(str(data.get("text", "")))
        original_send(topic, data, to_group)

    bs.net.send = send
    reports = []
    for scn in files:
        echoes.clear()
        bs.stack.stack(f"IC {scn.resolve()}")
        simstack.process()  # runs IC: resets the simulation and queues the file's commands
        simstack.process()  # runs the commands stamped 00:00:00.00
        while bs.sim.simt < seconds - 1e-9:
            bs.sim.step()
        reports.append(_report(bs, str(scn), list(echoes)))
    return reports


def _report(bs: Any, name: str, echoes: list[str]) -> dict[str, Any]:
    traf = bs.traf
    return {
        "file": name,
        "simt_s": float(bs.sim.simt),
        "echo": echoes,
        "aircraft": [
            {
                "id": traf.id[i],
                "type": traf.type[i],
                "lat_deg": float(traf.lat[i]),
                "lon_deg": float(traf.lon[i]),
                "alt_m": float(traf.alt[i]),
                "hdg_deg": float(traf.hdg[i]),
                "tas_mps": float(traf.tas[i]),
                "cas_mps": float(traf.cas[i]),
                "selalt_m": float(traf.selalt[i]),
                "route": [
                    {"name": n, "lat_deg": float(la), "lon_deg": float(lo)}
                    for n, la, lo in zip(
                        traf.ap.route[i].wpname,
                        traf.ap.route[i].wplat,
                        traf.ap.route[i].wplon,
                        strict=True,
                    )
                ],
            }
            for i in range(traf.ntraf)
        ],
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: print the JSON report on stdout; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE.scn")
    parser.add_argument("--workdir", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=0.0)
    args = parser.parse_args(argv)
    with contextlib.redirect_stdout(sys.stderr):
        reports = load_in_bluesky(args.files, args.workdir, args.seconds)
    print(json.dumps(reports))
    return 0


if __name__ == "__main__":
    sys.exit(main())
