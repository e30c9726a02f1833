"""The receive path never crashes on garbage: >= 100,000 random and mutated datagrams."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import SurveillanceSettings
from atm_dnf.state import FleetState
from atm_dnf.surveillance.codec import Broadcaster, Identity
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance
from atm_dnf.surveillance.signing import SecureMAVLink, key_from_passphrase

N = 4
N_DATAGRAMS = 100_000  # per signing mode below: half each
SEED = 424242
FRAME = LocalFrame(37.62, -122.38, 3000.0)


def _genuine_packets(key: bytes | None) -> list[bytes]:
    ids = [Identity.for_aircraft(k + 1, f"A{k + 1}") for k in range(N)]
    rng = np.random.default_rng(1)
    out: list[bytes] = []
    for message in ("ADSB_VEHICLE", "GLOBAL_POSITION_INT"):
        b = Broadcaster(ids, FRAME, message, key=key)
        for t in range(20):
            pos, vel = rng.normal(0, 100, (N, 3)), rng.normal(0, 30, (N, 3))
            for d in b.encode(float(t), range(N), pos, vel, rng.normal(0, 1, (N, 3))):
                out.extend(d.packets)
    return out


def _random_valid_crc(rng: np.random.Generator, key: bytes | None) -> bytes:
    """A well-formed packet (correct CRC, maybe a good signature) with absurd field values."""
    sysid = int(rng.integers(0, 256))
    mav = SecureMAVLink(sysid, int(rng.integers(0, 256)), key=key, sign_outgoing=key is not None)
    mav.seq = int(rng.integers(0, 256))
    kind = int(rng.integers(4))
    i32 = lambda: int(rng.integers(-(2**31), 2**31))  # noqa: E731
    u16 = lambda: int(rng.integers(0, 2**16))  # noqa: E731
    i16 = lambda: int(rng.integers(-(2**15), 2**15))  # noqa: E731
    if kind == 0:
        msg = common.MAVLink_adsb_vehicle_message(
            int(rng.integers(0, 2**32)),
            i32(),
            i32(),
            int(rng.integers(256)),
            i32(),
            u16(),
            u16(),
            i16(),
            bytes(rng.integers(0, 256, 9, dtype=np.uint8)),
            int(rng.integers(256)),
            int(rng.integers(256)),
            u16(),
            u16(),
        )
    elif kind == 1:
        msg = common.MAVLink_global_position_int_message(
            int(rng.integers(0, 2**32)), i32(), i32(), i32(), i32(), i16(), i16(), i16(), u16()
        )
    elif kind == 2:
        specials = [np.nan, np.inf, -np.inf, 1e38, -0.0]
        vals = [
            float(rng.choice(specials)) if rng.random() < 0.3 else float(rng.normal(0, 5))
            for _ in range(6)
        ]
        msg = common.MAVLink_attitude_message(int(rng.integers(0, 2**32)), *vals)
    else:
        msg = common.MAVLink_heartbeat_message(int(rng.integers(256)), 3, 0, 0, 4, 3)
    return mav.pack(msg)


def _mutate(rng: np.random.Generator, packet: bytes) -> bytes:
    b = bytearray(packet)
    op = int(rng.integers(6))
    if op == 0:  # flip bits
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(len(b)))] ^= 1 << int(rng.integers(8))
    elif op == 1:  # truncate
        b = b[: int(rng.integers(0, len(b)))]
    elif op == 2:  # append junk
        b += bytes(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8))
    elif op == 3:  # corrupt the length / flags header bytes
        b[int(rng.integers(1, 3))] = int(rng.integers(256))
    elif op == 4:  # random byte overwrite of the payload
        k = int(rng.integers(10, max(11, len(b))))
        b[k % len(b)] = int(rng.integers(256))
    else:  # swap the system id (a genuine signature now fails)
        b[5] = int(rng.integers(256))
    return bytes(b)


def _datagrams(rng: np.random.Generator, genuine: list[bytes], key: bytes | None, n: int):
    for _ in range(n):
        r = rng.random()
        if r < 0.3:
            length = int(rng.integers(0, 300))
            data = bytes(rng.integers(0, 256, length, dtype=np.uint8))
            if length and rng.random() < 0.5:
                data = bytes([int(rng.choice([0xFD, 0xFE]))]) + data[1:]
        elif r < 0.7:
            data = _mutate(rng, genuine[int(rng.integers(len(genuine)))])
        elif r < 0.9:
            data = _random_valid_crc(rng, key if rng.random() < 0.5 else None)
        else:
            parts = [
                genuine[int(rng.integers(len(genuine)))] for _ in range(int(rng.integers(2, 5)))
            ]
            parts[int(rng.integers(len(parts)))] = _mutate(rng, parts[0])
            data = b"".join(parts)
        yield data


@pytest.mark.parametrize("signing", [False, True])
def test_receive_path_survives_garbage(signing):
    s = SurveillanceSettings(
        kind="mavlink", rate_hz=10.0, signing=signing, key_passphrase="fuzz key"
    )
    key = key_from_passphrase("fuzz key") if signing else None
    sv = MavlinkSurveillance(
        s,
        agent_ids=[f"A{k + 1}" for k in range(N)],
        radius_m=np.ones(N),
        frame=FRAME,
        physics_hz=100,
        seed=0,
        max_events=1000,
    )
    truth = KinematicModel(N).reset(FleetState(np.zeros((N, 3)), np.zeros((N, 3)), np.zeros(N)))
    sv.reset(truth, 0.0)
    rng = np.random.default_rng(SEED + signing)
    genuine = _genuine_packets(key)
    n = N_DATAGRAMS // 2
    before = sum(x.delivered + x.rejected for x in sv.statistics())
    for k, data in enumerate(_datagrams(rng, genuine, key, n)):
        sv.inject(k % N, data, 1.0 + k * 1e-4)
    st = sv.statistics()
    handled = sum(x.delivered + x.rejected for x in st) - before
    assert handled >= n * 0.9  # almost every datagram yields at least one verdict
    assert sum(x.rejected for x in st) > n / 2
    tt = sv.tracks(1.0 + n * 1e-4)
    for name in ("position_m", "orientation_rad", "speed_mps"):
        arr = getattr(tt, name)
        assert np.all(np.isfinite(arr[tt.valid])), name
    events = sv.drain_events()
    assert len(events) <= 1001 and events[-1].kind == "events_suppressed"


def test_decode_packets_survives_mutated_packets():
    """The fast path for the fleet's own packets is robust too (20,000 mutations)."""
    rng = np.random.default_rng(SEED)
    key = key_from_passphrase("fuzz key")
    genuine = _genuine_packets(key)
    rx = SecureMAVLink(key=key)
    accepted = 0
    for _ in range(20_000):
        packets = [_mutate(rng, genuine[int(rng.integers(len(genuine)))]) for _ in range(2)]
        msgs, rejections = rx.decode_packets(packets)
        assert len(msgs) + len(rejections) == 2
        accepted += len(msgs)
    assert accepted < 20_000 * 2 * 0.2  # mutations are caught (CRC, length, signature)
