"""Packets packed as arrays are pymavlink's own, byte for byte (and unpack back); so are the
fleet's broadcasts and heartbeats packed that way."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import LocalFrame
from atm_dnf.surveillance.codec import Broadcaster, Identity
from atm_dnf.surveillance.fleet_broadcast import interpret_fleet, unpack_fleet, unpack_plain
from atm_dnf.surveillance.frame_kernel import x25_crc
from atm_dnf.surveillance.heartbeat import HeartbeatBeacon
from atm_dnf.surveillance.packet_arrays import PacketArrays, payload_dtype

TYPES = [
    common.MAVLink_attitude_message,
    common.MAVLink_adsb_vehicle_message,
    common.MAVLink_global_position_int_message,
    common.MAVLink_heartbeat_message,
]
M = 40  # packets per draw
DRAWS = 25


def _random_columns(cls: Any, rng: np.random.Generator, m: int) -> dict[str, np.ndarray]:
    """Random values of every field, often zero (trailing zeros are trimmed on the wire)."""
    dtype = payload_dtype(cls)
    out: dict[str, np.ndarray] = {}
    for name in dtype.names or ():
        f = dtype.fields[name][0]  # type: ignore[index]
        zero = rng.random(m) < 0.3
        if f.kind == "S":
            letters = rng.integers(0, 26, (m, f.itemsize))
            out[name] = np.array(
                [bytes(65 + x for x in row[: rng.integers(0, f.itemsize + 1)]) for row in letters],
                dtype=f"S{f.itemsize}",
            )
        elif f.kind in "iu":
            info = np.iinfo(f)
            values = rng.integers(info.min, info.max, m, endpoint=True, dtype=np.int64)
            out[name] = np.where(zero, 0, values)
        else:
            out[name] = np.where(zero, 0.0, rng.normal(0.0, 10.0, m) ** 3)
    return out


def _pymavlink_packets(cls: Any, columns: dict[str, np.ndarray], seq, sysid, compid: int):
    out = []
    for k in range(len(seq)):
        mav = common.MAVLink(None, srcSystem=int(sysid[k]), srcComponent=compid)
        mav.seq = int(seq[k])
        args = {name: columns[name][k].item() for name in columns}
        if cls is common.MAVLink_adsb_vehicle_message:
            args["callsign"] = columns["callsign"][k].item()
        msg = cls(**{n: args[n] for n in cls.fieldnames})
        out.append(msg.pack(mav))
    return out


@pytest.mark.parametrize("cls", TYPES, ids=lambda c: c.msgname)
def test_packed_arrays_equal_pymavlink_pack_byte_for_byte(cls: Any) -> None:
    rng = np.random.default_rng(cls.id)
    arrays = PacketArrays(cls)
    n_trimmed = 0
    for _ in range(DRAWS):
        columns = _random_columns(cls, rng, M)
        seq = rng.integers(0, 256, M)
        sysid = rng.integers(1, 256, M)
        got = arrays.pack(columns, seq.tolist(), sysid.tolist(), 1)
        expected = _pymavlink_packets(cls, columns, seq, sysid, 1)
        assert got == expected
        n_trimmed += sum(len(p) < arrays.size + 12 for p in expected)
        unpacked = arrays.unpack(got)
        assert unpacked is not None
        payloads, ids = unpacked
        assert np.array_equal(ids, sysid)
        for name in payloads.dtype.names or ():
            if payloads.dtype.fields[name][0].kind == "f":  # type: ignore[index]
                assert np.array_equal(
                    payloads[name], columns[name].astype(np.float32), equal_nan=True
                )
            else:
                assert np.array_equal(payloads[name], columns[name])
    assert n_trimmed > 0  # the trimming of trailing zeros was exercised


def test_all_zero_payload_keeps_one_byte() -> None:
    cls = common.MAVLink_heartbeat_message
    columns = {n: np.zeros(3, dtype=np.int64) for n in payload_dtype(cls).names or ()}
    got = PacketArrays(cls).pack(columns, [0, 1, 255], [1, 2, 3], 0)
    assert got == _pymavlink_packets(cls, columns, [0, 1, 255], [1, 2, 3], 0)
    assert got is not None and all(len(p) == 10 + 1 + 2 for p in got)


@pytest.mark.parametrize(
    ("field", "value"),
    [("time_boot_ms", -1), ("time_boot_ms", 2**32), ("roll", 1e39), ("time_boot_ms", 1.5)],
)
def test_values_struct_refuses_are_not_packed(field: str, value: float) -> None:
    """Out-of-range integers, non-integers in integer fields and float32 overflow: None
    (the caller packs with pymavlink, which raises)."""
    cls = common.MAVLink_attitude_message
    columns: dict[str, Any] = {n: np.zeros(2) for n in payload_dtype(cls).names or ()}
    columns["time_boot_ms"] = np.zeros(2, dtype=np.int64)
    columns[field] = np.array([0, value])
    assert PacketArrays(cls).pack(columns, [0, 0], [1, 2], 1) is None


def test_unpack_refuses_what_is_not_plain() -> None:
    cls = common.MAVLink_attitude_message
    arrays = PacketArrays(cls)
    columns: dict[str, Any] = {n: np.ones(1) for n in payload_dtype(cls).names or ()}
    columns["time_boot_ms"] = np.ones(1, dtype=np.int64)
    packets = arrays.pack(columns, [3], [4], 1)
    assert packets is not None
    good = packets[0]
    bad_crc = good[:-1] + bytes(((good[-1] + 1) % 256,))
    signed_flag = good[:2] + b"\x01" + good[3:]
    other_type = PacketArrays(common.MAVLink_global_position_int_message)
    assert arrays.unpack([good]) is not None
    for packet in (bad_crc, signed_flag, good[:-3], b""):
        assert arrays.unpack([good, packet]) is None
    assert other_type.unpack([good]) is None


def _broadcasters(message: str, system_ids: list[int], rng: np.random.Generator):
    frame = LocalFrame(37.62, -122.38, 1500.0)
    ids = [Identity.for_aircraft(s, f"AC{s}") for s in system_ids]
    fast, reference = Broadcaster(ids, frame, message), Broadcaster(ids, frame, message)
    reference.packs_as_arrays = False
    assert fast.packs_as_arrays
    for a, b in zip(fast._links, reference._links, strict=True):
        a.seq = b.seq = int(rng.integers(0, 256))  # the wrap of 255 -> 0 is exercised
    return fast, reference


@pytest.mark.parametrize("message", ["ADSB_VEHICLE", "GLOBAL_POSITION_INT"])
def test_broadcasts_packed_as_arrays_equal_pymavlink_byte_for_byte(message: str) -> None:
    """Random seeded states (some beyond the fields' ranges: saturated), system ids and
    sequence numbers; with and without the flight model's body rates; 30 instants."""
    rng = np.random.default_rng(12)
    n = 16
    system_ids = sorted(rng.choice(np.arange(1, 200), n, replace=False).tolist())
    fast, reference = _broadcasters(message, system_ids, rng)
    n_saturated = 0
    for instant in range(30):
        t = 0.5 * instant
        index = sorted(rng.choice(n, int(rng.integers(1, n + 1)), replace=False).tolist())
        m = len(index)
        pos = rng.normal(0, 1, (m, 3)) * np.array([5000.0, 5000.0, 300.0])
        vel = (
            rng.normal(0, 1, (m, 3)) * np.array([80.0, 80.0, 5.0]) * rng.choice([1, 10], m)[:, None]
        )
        att = rng.uniform(-np.pi, np.pi, (m, 3))
        rates = None if instant % 3 == 0 else rng.normal(0, 0.3, (m, 3))
        got = fast.encode(t, index, pos, vel, att, rates)
        expected = reference.encode(t, index, pos, vel, att, rates)
        assert got == expected
        n_saturated += sum(d.saturated for d in got)
    assert n_saturated > 0
    assert [link.seq for link in fast._links] == [link.seq for link in reference._links]


def test_heartbeats_packed_as_arrays_equal_pymavlink_byte_for_byte() -> None:
    rng = np.random.default_rng(13)
    ids = [Identity.for_aircraft(s, f"AC{s}") for s in (1, 7, 42, 199)]
    fast, reference = HeartbeatBeacon(ids), HeartbeatBeacon(ids)
    reference.packs_as_arrays = False
    for a, b in zip(fast._links, reference._links, strict=True):
        a.seq = b.seq = int(rng.integers(250, 256))
    for t in range(12):
        index = sorted(rng.choice(4, int(rng.integers(0, 5)), replace=False).tolist())
        assert fast.encode(float(t), index) == reference.encode(float(t), index)
    assert [link.seq for link in fast._links] == [link.seq for link in reference._links]


def _fleet_reference(packets, frame):
    plain = [[unpack_plain(p) for p in d] for d in packets]
    if any(p is None for d in plain for p in d):
        return None
    return interpret_fleet(plain, frame)  # type: ignore[arg-type]


@pytest.mark.parametrize("message", ["ADSB_VEHICLE", "GLOBAL_POSITION_INT"])
def test_fleet_unpacked_as_arrays_equals_packet_by_packet(message: str) -> None:
    """unpack_fleet = unpack_plain of every packet + interpret_fleet, array for array, on
    random broadcasts; None exactly where they give None (a bad CRC, a signed flag, a
    third packet, a swapped order, mixed types, a mismatched system id)."""
    rng = np.random.default_rng(14)
    frame = LocalFrame(37.62, -122.38, 1500.0)
    n = 12
    fast, _ = _broadcasters(message, list(range(1, n + 1)), rng)
    other = Broadcaster(
        [Identity.for_aircraft(s, "X") for s in range(1, n + 1)],
        frame,
        "GLOBAL_POSITION_INT" if message == "ADSB_VEHICLE" else "ADSB_VEHICLE",
    )
    for instant in range(20):
        pos = rng.normal(0, 1, (n, 3)) * np.array([5000.0, 5000.0, 300.0])
        vel = rng.normal(0, 1, (n, 3)) * np.array([80.0, 80.0, 5.0])
        att = rng.uniform(-np.pi, np.pi, (n, 3))
        packets = [list(d.packets) for d in fast.encode(0.5 * instant, range(n), pos, vel, att)]
        variant = instant % 7
        k = int(rng.integers(0, n))
        if variant == 1:
            packets[k][1] = packets[k][1][:-1] + bytes(((packets[k][1][-1] + 1) % 256,))
        elif variant == 2:
            packets[k][0] = packets[k][0][:2] + b"\x01" + packets[k][0][3:]
        elif variant == 3:
            packets[k].append(packets[k][0])
        elif variant == 4:
            packets[k].reverse()
        elif variant == 5:
            mixed = other.encode(0.0, [k], pos[k : k + 1], vel[k : k + 1], att[k : k + 1])
            packets[k] = list(mixed[0].packets)
        elif variant == 6:
            packets[k][1] = packets[(k + 1) % n][1]
        got, expected = unpack_fleet(packets, frame), _fleet_reference(packets, frame)
        assert (got is None) == (expected is None) == (variant != 0), variant
        if got is not None and expected is not None:
            for name in expected.__dataclass_fields__:
                assert np.array_equal(getattr(got, name), getattr(expected, name)), name


def test_crc_kernel_is_pymavlinks_x25crc() -> None:
    """The compiled CRC equals x25crc(data + extra byte) on random data of every length."""
    rng = np.random.default_rng(15)
    for n in range(0, 300, 7):
        data = rng.integers(0, 256, n, dtype=np.uint8)
        extra = int(rng.integers(0, 256))
        expected = common.x25crc(data.tobytes() + bytes((extra,))).crc
        assert x25_crc(data, 0, n, extra) == expected
