"""MAVLink 2 signing: rejections, the pymavlink lock-out flaw and its fix, shared decoding."""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import LocalFrame
from atm_dnf.surveillance.codec import interpret
from atm_dnf.surveillance.receiver import apply_replay_rule
from atm_dnf.surveillance.signing import (
    BAD_SIGNATURE,
    REPLAY,
    UNSIGNED,
    ReplayGuard,
    SecureMAVLink,
    key_from_passphrase,
    signing_timestamp,
)

KEY = key_from_passphrase("scenario secret")
WRONG_KEY = key_from_passphrase("guess")
FRAME = LocalFrame(37.62, -122.38, 3000.0)
TEN_MINUTES = 600 * 100_000  # [10 us]


def _heartbeat(sender: SecureMAVLink, t_s: float) -> bytes:
    sender.signing.timestamp = max(sender.signing.timestamp, signing_timestamp(t_s))
    msg = common.MAVLink_attitude_message(int(t_s * 1000), 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    return sender.pack(msg)


def _sender(key=KEY, system_id=3, **kw) -> SecureMAVLink:
    return SecureMAVLink(system_id, 1, key=key, sign_outgoing=key is not None, **kw)


def test_key_is_sha256_of_passphrase():
    import hashlib

    assert KEY == hashlib.sha256(b"scenario secret").digest() and len(KEY) == 32


def test_genuine_accepted_unsigned_wrong_key_and_replay_rejected():
    rx = SecureMAVLink(key=KEY, guard=ReplayGuard())
    genuine = _heartbeat(_sender(), 1.0)
    msgs, rej = rx.parse_datagram(genuine)
    assert [m.get_type() for m in msgs] == ["ATTITUDE"] and rej == []
    _, rej = rx.parse_datagram(genuine)  # replayed bytes
    assert [r.reason for r in rej] == [REPLAY]
    _, rej = rx.parse_datagram(_heartbeat(_sender(key=None), 2.0))
    assert [r.reason for r in rej] == [UNSIGNED]
    _, rej = rx.parse_datagram(_heartbeat(_sender(key=WRONG_KEY), 3.0))
    assert [r.reason for r in rej] == [BAD_SIGNATURE]
    assert rej[0].system_id == 3


def test_old_new_stream_rejected_like_pymavlink():
    rx = SecureMAVLink(key=KEY, guard=ReplayGuard())
    rx.parse_datagram(_heartbeat(_sender(system_id=1), 1000.0))
    _, rej = rx.parse_datagram(_heartbeat(_sender(system_id=2), 1000.0 - 61.0))
    assert [r.reason for r in rej] == [REPLAY]  # a new stream > 1 min behind
    msgs, _ = rx.parse_datagram(_heartbeat(_sender(system_id=4), 1000.0 - 59.0))
    assert len(msgs) == 1


def _forged_future(system_id: int) -> bytes:
    """A packet claiming to be from ``system_id``, wrong key, timestamp 10 min ahead."""
    forger = _sender(key=WRONG_KEY, system_id=system_id)
    forger.signing.timestamp = signing_timestamp(1.0) + TEN_MINUTES
    return forger.pack(common.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


def test_stock_pymavlink_is_locked_out_by_one_forged_packet():
    """Documents the 2.4.50 flaw that SecureMAVLink fixes."""
    stock = common.MAVLink(None)
    stock.signing.secret_key = KEY
    stock.robust_parsing = True
    sender = _sender()
    assert stock.parse_buffer(_heartbeat(sender, 1.0))[0].get_type() == "ATTITUDE"
    bad = stock.parse_buffer(_forged_future(3))
    assert bad[0].get_type() == "BAD_DATA"
    later = stock.parse_buffer(_heartbeat(sender, 2.0))
    assert later[0].get_type() == "BAD_DATA"  # genuine packet now looks like a replay


def test_genuine_sender_survives_forged_future_packet():
    rx = SecureMAVLink(key=KEY, guard=ReplayGuard())
    sender = _sender()
    assert len(rx.parse_datagram(_heartbeat(sender, 1.0))[0]) == 1
    _, rej = rx.parse_datagram(_forged_future(3))
    assert [r.reason for r in rej] == [BAD_SIGNATURE]
    for k in range(2, 12):
        msgs, rej = rx.parse_datagram(_heartbeat(sender, float(k)))
        assert len(msgs) == 1 and rej == []


def test_shared_verifier_plus_guards_equals_decoder_per_receiver():
    """Decode once (verify) and apply each receiver's replay rule == one decoder per receiver."""
    rng = np.random.default_rng(11)
    n_rx = 5
    senders = [_sender(system_id=s) for s in (1, 2, 3)]
    history: list[bytes] = []
    verifier = SecureMAVLink(key=KEY, guard=None)
    guards = [ReplayGuard() for _ in range(n_rx)]
    decoders = [SecureMAVLink(key=KEY, guard=ReplayGuard()) for _ in range(n_rx)]
    kinds = ["genuine", "replay", "forged", "unsigned", "future_forged"]
    for step in range(600):
        t = 1.0 + 0.05 * step
        kind = kinds[int(rng.integers(len(kinds)))] if history else "genuine"
        if kind == "genuine":
            data = _heartbeat(senders[int(rng.integers(3))], t)
            history.append(data)
        elif kind == "replay":
            data = history[int(rng.integers(len(history)))]
        elif kind == "forged":
            data = _heartbeat(_sender(key=WRONG_KEY, system_id=int(rng.integers(1, 4))), t)
        elif kind == "unsigned":
            data = _heartbeat(_sender(key=None, system_id=int(rng.integers(1, 4))), t)
        else:
            data = _forged_future(int(rng.integers(1, 4)))
        receivers = np.flatnonzero(rng.random(n_rx) < 0.6)
        msgs, rej = verifier.parse_datagram(data)
        reports, bad = interpret([msgs], FRAME)
        for r in receivers:
            shared_ok, shared_rej = apply_replay_rule(guards[r], reports[0], rej + bad[0])
            own_msgs, own_rej = decoders[r].parse_datagram(data)
            own_reports, own_bad = interpret([own_msgs], FRAME)
            assert [(x.system_id, x.signature) for x in shared_ok] == [
                (x.system_id, x.signature) for x in own_reports[0]
            ]
            assert sorted(x.reason for x in shared_rej) == sorted(
                x.reason for x in own_rej + own_bad[0]
            )
    for g, d in zip(guards, decoders, strict=True):
        assert g.stream_timestamps == d.guard.stream_timestamps


def test_decode_packets_agrees_with_the_byte_stream_parser():
    """The fleet's fast path (known packet boundaries) takes the same decisions."""
    rng = np.random.default_rng(5)
    streams = (
        SecureMAVLink(key=KEY, guard=ReplayGuard()),
        SecureMAVLink(key=KEY, guard=ReplayGuard()),
    )
    senders = [
        _sender(system_id=1),
        _sender(key=WRONG_KEY, system_id=2),
        _sender(key=None, system_id=3),
    ]
    sent: list[bytes] = []
    for step in range(300):
        if sent and rng.random() < 0.2:
            packet = sent[int(rng.integers(len(sent)))]  # replay
        else:
            packet = _heartbeat(senders[int(rng.integers(3))], 1.0 + 0.01 * step)
            sent.append(packet)
        if rng.random() < 0.2:  # corrupt one byte
            b = bytearray(packet)
            b[int(rng.integers(len(b)))] ^= 0x10
            packet = bytes(b)
        a_msgs, a_rej = streams[0].parse_datagram(packet)
        b_msgs, b_rej = streams[1].decode_packets([packet])
        assert [m.get_type() for m in a_msgs] == [m.get_type() for m in b_msgs]
        assert [r.reason for r in a_rej][:1] == [r.reason for r in b_rej][:1]
