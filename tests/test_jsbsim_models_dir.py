"""The private JSBSim model copy has no side effects: no files in cwd, no sockets, many 737s."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.dynamics.jsbsim_fdm import JSBSimAircraft, ModelSetupError, TrimRequest, quiet_jsbsim
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels, packaged_root, strip_side_effects
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import load_profile
from atm_dnf.state import Commands, FleetState


def socket_fds() -> set[str]:
    fd_dir = Path("/proc/self/fd")
    out = set()
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:"):
            out.add(target)
    return out


def test_packaged_737_has_sockets_and_copy_has_none(tmp_path: Path) -> None:
    removed = strip_side_effects(packaged_root() / "aircraft/737/737.xml", tmp_path / "737.xml")
    assert sorted(removed) == ["input port=5137", "input port=5139 rate=20 type=QTJSBSIM"]
    text = (tmp_path / "737.xml").read_text()
    assert "<input" not in text.split("</aerodynamics>")[1]


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc")
def test_several_737s_in_one_process_open_no_socket_and_write_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    before_fds = socket_fds()
    profile = load_profile("737")
    model = JSBSimModel([profile] * 3, LocalFrame(47.0, 8.0, 9144.0), autopilot_hz=30)
    initial = FleetState(
        np.array([[0.0, 0.0, 0.0], [0.0, 20_000.0, 0.0], [0.0, 40_000.0, 0.0]]),
        np.zeros((3, 3)),
        np.full(3, 230.0),
    )
    model.reset(initial)
    for _ in range(60):
        state = model.step(Commands(np.full(3, 230.0), np.zeros((3, 3))), 1.0 / 30.0)
    assert np.all(np.abs(state.speed_mps - 230.0) < 1.0)
    assert socket_fds() == before_fds
    # The ports the packaged 737 would have opened are still free.
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", 5137))
    assert list(tmp_path.iterdir()) == []


def test_private_copy_is_removed_on_close() -> None:
    models = PrivateModels()
    models.prepare("c172p")
    folder = models.aircraft_path.parent
    assert (folder / "aircraft/c172p/c172p.xml").is_file()
    models.close()
    assert not folder.exists()


def test_unknown_model_and_missing_property_are_errors() -> None:
    quiet_jsbsim()
    with PrivateModels() as models:
        with pytest.raises(FileNotFoundError):
            models.prepare("no_such_plane")
        # "ball" loads but has no flight controls: the hasNode check names it.
        with pytest.raises(ModelSetupError, match="ball"):
            JSBSimAircraft(models, "ball", piston=False, retract_gear=False)


def test_trim_reports_what_it_reached() -> None:
    quiet_jsbsim()
    with PrivateModels() as models:
        ac = JSBSimAircraft(models, "c172p", piston=True, retract_gear=False)
        trim = ac.trim(TrimRequest(37.6, -122.4, 1500.0, 50.0, 1.0, 0.0))
    assert trim.airspeed_mps == pytest.approx(50.0, abs=1e-6)
    assert abs(trim.gamma_rad) < 1e-6
    assert 0.0 < trim.throttle < 1.0
    assert trim.theta_rad == pytest.approx(trim.alpha_rad, abs=1e-6)  # level flight
