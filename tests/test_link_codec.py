"""MavCodec: frames round-trip, garbage is counted (never raised), signing rejects strangers."""

from __future__ import annotations

import random

import pytest

from onboard.errors import LinkError
from onboard.link.codec import MavCodec, signing_timestamp
from onboard.link.dialect import soilprobe as dialect

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
T0 = 1_800_000_000.0  # a fixed wall clock (Unix s)


def _heartbeat(codec: MavCodec) -> bytes:
    msg = codec.mav.heartbeat_encode(
        dialect.MAV_TYPE_ONBOARD_CONTROLLER, dialect.MAV_AUTOPILOT_INVALID, 0, 0,
        dialect.MAV_STATE_ACTIVE,
    )  # fmt: skip
    return codec.encode(msg)


def test_round_trip_ids_and_seq() -> None:
    tx, rx = MavCodec(7, 158), MavCodec(7, 191)
    frames = [_heartbeat(tx) for _ in range(300)]
    assert frames[0][0] == dialect.PROTOCOL_MARKER_V2
    got = [m for f in frames for m in rx.decode(f)]
    assert len(got) == 300
    assert [m.get_seq() for m in got[:3]] == [0, 1, 2]
    assert got[256].get_seq() == 0  # wraps
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in got} == {(7, 158)}
    assert got[0].type == dialect.MAV_TYPE_ONBOARD_CONTROLLER
    assert rx.stats["frames_in"] == 300 and tx.stats["frames_out"] == 300
    assert rx.stats["lost_frames"] == 0


def test_several_frames_in_one_datagram() -> None:
    tx, rx = MavCodec(1, 158), MavCodec(1, 191)
    assert len(rx.decode(_heartbeat(tx) + _heartbeat(tx) + _heartbeat(tx))) == 3


def test_lost_frames_counted_from_seq() -> None:
    tx, rx = MavCodec(1, 158), MavCodec(1, 191)
    frames = [_heartbeat(tx) for _ in range(10)]
    for i in (0, 1, 5, 9):
        rx.decode(frames[i])
    assert rx.stats["lost_frames"] == 6


def test_garbage_counted_by_reason_never_raised() -> None:
    tx, rx = MavCodec(1, 158), MavCodec(1, 191)
    good = _heartbeat(tx)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    assert rx.decode(bytes(bad_crc)) == []
    assert rx.stats["bad_crc"] == 1
    assert rx.decode(good[:-4]) == []
    assert rx.stats["truncated"] == 1
    assert rx.decode(b"hello world") == []
    assert rx.stats["bad_prefix"] >= 1
    unknown = bytearray(good)
    unknown[7:10] = (12345).to_bytes(3, "little")  # an id no dialect defines
    assert rx.decode(bytes(unknown)) == []
    assert rx.stats["unknown_id"] == 1
    # A truncated frame does not swallow the next datagram.
    assert len(rx.decode(good)) == 1

    rng = random.Random(4)
    for _ in range(3000):
        junk = bytearray(good * 2)
        for _ in range(rng.randint(1, 4)):
            junk[rng.randrange(len(junk))] = rng.getrandbits(8)
        rx.decode(bytes(junk[: rng.randint(0, len(junk))]))
        rx.decode(bytes([0xFD]) + rng.randbytes(rng.randint(0, 300)))
    assert sum(v for k, v in rx.stats.items() if k.startswith("bad_") or k == "truncated") > 3000


def test_encode_out_of_range_is_link_error() -> None:
    codec = MavCodec(1, 191)
    msg = codec.mav.named_value_int_encode(0, b"X", 2**40)
    with pytest.raises(LinkError, match="NAMED_VALUE_INT"):
        codec.encode(msg)


def test_bad_ids_rejected() -> None:
    with pytest.raises(LinkError, match="system_id"):
        MavCodec(0, 191)
    with pytest.raises(LinkError, match="signing_key"):
        MavCodec(1, 191, signing_key=b"short")


def test_signing_accepts_good_rejects_unsigned_and_wrong_key() -> None:
    clock = lambda: T0  # noqa: E731
    signed_tx = MavCodec(1, 158, signing_key=KEY, link_id=3, wall_clock=clock)
    plain_tx = MavCodec(2, 158)
    wrong_tx = MavCodec(3, 158, signing_key=OTHER_KEY, wall_clock=clock)
    rx = MavCodec(1, 191, signing_key=KEY, wall_clock=clock)

    frame = _heartbeat(signed_tx)
    assert frame[2] & dialect.MAVLINK_IFLAG_SIGNED
    assert len(frame) == 12 + 9 + 13  # header + heartbeat payload + CRC + signature
    (msg,) = rx.decode(frame)
    assert msg._signed and msg._link_id == 3

    assert rx.decode(_heartbeat(plain_tx)) == []
    assert rx.decode(_heartbeat(wrong_tx)) == []
    assert rx.decode(frame) == []  # a replay: its timestamp is not newer
    assert rx.stats["unsigned"] == 1
    assert rx.stats["bad_signature"] == 2
    assert rx.stats["frames_in"] == 1
    assert rx.signing_counters()["goodsig"] == 1


def test_allow_unsigned_callback() -> None:
    radio = dialect.MAVLINK_MSG_ID_RADIO_STATUS
    rx = MavCodec(1, 191, signing_key=KEY, allow_unsigned=lambda msgid: msgid == radio)
    tx = MavCodec(2, 158)
    radio_frame = tx.encode(tx.mav.radio_status_encode(200, 190, 80, 10, 10, 0, 0))
    assert len(rx.decode(radio_frame)) == 1
    assert rx.decode(_heartbeat(tx)) == []
    assert rx.stats["unsigned_accepted"] == 1 and rx.stats["unsigned"] == 1


def test_signing_timestamp_follows_wall_clock() -> None:
    now = [T0]
    tx = MavCodec(1, 158, signing_key=KEY, wall_clock=lambda: now[0])
    assert tx.mav.signing.timestamp == signing_timestamp(T0)
    now[0] += 3600.0
    frame = _heartbeat(tx)
    stamp = int.from_bytes(frame[-12:-6], "little")
    assert stamp == signing_timestamp(T0 + 3600.0)
    assert signing_timestamp(1_420_070_401.0) == 100_000


def test_disable_signing() -> None:
    tx = MavCodec(1, 158, signing_key=KEY)
    tx.disable_signing()
    assert not tx.signing_enabled
    assert not _heartbeat(tx)[2] & dialect.MAVLINK_IFLAG_SIGNED


def test_framing_matches_pymavlinks_stream_parser() -> None:
    """decode splits a datagram by the frames' length bytes; on good and damaged datagrams alike it
    accepts exactly the frames that pymavlink's own byte-stream parser accepts."""
    tx = MavCodec(1, 158)
    frames = [_heartbeat(tx) for _ in range(4)]
    rng = random.Random(11)
    for trial in range(2000):
        data = bytearray(b"".join(frames[: rng.randint(1, 4)]))
        if trial % 2:
            for _ in range(rng.randint(1, 3)):
                data[rng.randrange(len(data))] = rng.getrandbits(8)
        if trial % 3 == 0:
            data = bytearray(rng.randbytes(rng.randint(0, 5))) + data
        ours = MavCodec(1, 191).decode(bytes(data))
        ref = dialect.MAVLink(None)
        ref.robust_parsing = True
        theirs = [m for m in ref.parse_buffer(bytes(data)) or []
                  if m.get_msgId() not in (dialect.MAVLINK_MSG_ID_BAD_DATA, dialect.MAVLINK_MSG_ID_UNKNOWN)]
        assert [bytes(m.get_msgbuf()) for m in ours] == [bytes(m.get_msgbuf()) for m in theirs]


def test_garbage_between_frames_and_bad_flags() -> None:
    tx, rx = MavCodec(1, 158), MavCodec(1, 191)
    hb = _heartbeat(tx)
    assert len(rx.decode(b"xx" + hb + b"\x00\x01" + hb)) == 2
    assert rx.stats["bad_prefix"] == 2
    flagged = bytearray(hb)
    flagged[2] = 0x02  # an incompat flag no one defines
    assert rx.decode(bytes(flagged) + hb) != [] and rx.stats["bad_flags"] == 1
