"""MAVLink 2 codec, sans-I/O: datagram bytes in -> messages, message -> frame bytes.

Wraps the generated dialect's ``MAVLink`` class (never ``mavutil``: no environment variables, no
module globals). One ``decode`` call takes one UDP datagram, which holds whole frames; bytes left
over at its end are a truncated frame and are dropped, so one bad datagram never corrupts the next.
Bad data is counted by reason in ``stats`` and never raised.

Signing (MAVLink 2): ``configure_signing`` sets the fields of pymavlink's ``MAVLink.signing``. With
a key set, unsigned and wrongly signed frames are rejected and counted (``unsigned``,
``bad_signature``) unless ``allow_unsigned(msgid)`` accepts them (``unsigned_accepted``).
"""

from __future__ import annotations

import hashlib
import logging
import math
import struct
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from fastcrc import crc16
from numpy.typing import NDArray

from onboard.errors import LinkError
from onboard.link.dialect import soilprobe as dialect

log = logging.getLogger(__name__)

#: MAVLink signing timestamps count 10 us steps since 2015-01-01 00:00 UTC (Unix 1420070400 s).
SIGNING_EPOCH_UNIX_S = 1_420_070_400

_STAT_KEYS = (
    "datagrams", "frames_in", "frames_out", "lost_frames", "bad_prefix", "bad_crc", "bad_length",
    "bad_flags", "bad_payload", "bad_signature", "unsigned", "unsigned_accepted", "unknown_id",
    "truncated", "bad_other",
)  # fmt: skip

# Substrings of pymavlink's MAVLink_bad_data.reason -> our stats key (first match wins).
_REASONS = (
    ("Bad prefix", "bad_prefix"),
    ("invalid MAVLink prefix", "bad_prefix"),
    ("invalid MAVLink CRC", "bad_crc"),
    ("invalid MAVLink message length", "bad_length"),
    ("invalid incompat_flags", "bad_flags"),
    ("Unable to unpack MAVLink header", "bad_length"),
    ("Unable to unpack MAVLink CRC", "bad_length"),
    ("Unable to", "bad_payload"),
    ("Bad message", "bad_payload"),
)


_V1, _V2 = dialect.PROTOCOL_MARKER_V1, dialect.PROTOCOL_MARKER_V2
_IFLAG_SIGNED = dialect.MAVLINK_IFLAG_SIGNED
_SIG_LEN = dialect.MAVLINK_SIGNATURE_BLOCK_LEN
#: Signature bytes by incompat_flags (0 unsigned, 13 signed); any other flag gets an impossible
#: length, which sends the datagram down the careful path (and counts it as bad_flags).
_SIG_EXTRA: tuple[int, ...] = (0, _SIG_LEN) + (1 << 20,) * 254
#: Frame bytes besides the payload: header and CRC.
_V2_OVERHEAD = dialect.HEADER_LEN_V2 + 2
_V1_OVERHEAD = dialect.HEADER_LEN_V1 + 2

# SOILPROBE_SAMPLE_BATCH read in bulk (MavCodec.decode_batch): its fields in wire order, then the
# int16 samples, which are last on the wire.
_BATCH = dialect.MAVLink_soilprobe_sample_batch_message
_BATCH_ID = dialect.MAVLINK_MSG_ID_SOILPROBE_SAMPLE_BATCH
_BATCH_HEAD = struct.Struct("<QffHHHH")
#: The v2 header (magic, len, incompat, compat, seq, sysid, compid, msgid as 16 + 8 bits) and then
#: _BATCH_HEAD: what decode_batch reads before the samples.
_FRAME_HEAD = struct.Struct("<BBBBBBBHB" + _BATCH_HEAD.format[1:])
_INF = math.inf
_BATCH_MAX = _BATCH.unpacker.size  # 254
_BATCH_COUNT = 115
_BATCH_CRC_EXTRA = bytes([_BATCH.crc_extra])
_HDR = dialect.HEADER_LEN_V2
_INT16_LE = np.dtype("<i2")
if _BATCH.unpacker.format != f"<QffHHHH{_BATCH_COUNT}h":  # the dialect changed: say so at import
    raise ImportError(f"SOILPROBE_SAMPLE_BATCH wire layout is {_BATCH.unpacker.format}")
#: (system id, component id, sensor_id, flags, time_usec, rate, scale, seq, samples[:count]).
BatchFields = tuple[int, int, int, int, int, float, float, int, NDArray[np.int16]]


def signing_timestamp(unix_time_s: float) -> int:
    """MAVLink signing timestamp (10 us units since 2015-01-01) for a Unix time in s."""
    return max(0, int((unix_time_s - SIGNING_EPOCH_UNIX_S) * 100_000))


class MavCodec:
    """Encoder/decoder for one MAVLink component (``system_id``, ``component_id``).

    ``mav`` is the dialect's ``MAVLink`` object, for building messages
    (``codec.mav.heartbeat_encode(...)``). ``stats`` counts frames and bad data by reason.
    ``wall_clock`` (Unix s) only feeds the outgoing signing timestamp. Not thread-safe: one codec
    per thread (or a lock around it).
    """

    def __init__(
        self,
        system_id: int,
        component_id: int,
        signing_key: bytes | None = None,
        *,
        link_id: int = 0,
        sign_outgoing: bool = True,
        allow_unsigned: Callable[[int], bool] | None = None,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        if not 1 <= system_id <= 255:
            raise LinkError(f"system_id: must be 1..255, got {system_id}")
        if not 0 <= component_id <= 255:
            raise LinkError(f"component_id: must be 0..255, got {component_id}")
        self.system_id = system_id
        self.component_id = component_id
        self.mav = dialect.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        # Garbage becomes MAVLink_bad_data instead of an exception.
        self.mav.robust_parsing = True
        self.stats: dict[str, int] = dict.fromkeys(_STAT_KEYS, 0)
        self._wall_clock = wall_clock
        self._last_seq: dict[tuple[int, int], int] = {}
        self._statustext_id = 0
        self._stock_check = self.mav.check_signature
        self._unsigned_batches = True  # the signing policy takes unsigned sample batches
        self.mav.check_signature = self._check_signature  # type: ignore[method-assign,assignment]
        if signing_key is not None:
            self.configure_signing(
                signing_key, link_id=link_id, sign_outgoing=sign_outgoing,
                allow_unsigned=allow_unsigned,
            )  # fmt: skip

    # -- signing ---------------------------------------------------------------------------------

    def configure_signing(
        self,
        secret_key: bytes,
        *,
        link_id: int = 0,
        sign_outgoing: bool = True,
        allow_unsigned: Callable[[int], bool] | None = None,
        initial_timestamp: int | None = None,
    ) -> None:
        """Set the 32-byte secret key; sign outgoing frames and check incoming ones.

        ``allow_unsigned(msgid) -> bool`` may accept an unsigned (or badly signed) frame anyway,
        e.g. RADIO_STATUS. ``initial_timestamp`` (10 us since 2015) defaults to the wall clock.
        """
        if len(secret_key) != 32:
            raise LinkError(f"signing_key: must be 32 bytes, got {len(secret_key)}")
        if not 0 <= link_id <= 255:
            raise LinkError(f"link_id: must be 0..255, got {link_id}")
        s = self.mav.signing
        s.secret_key = bytes(secret_key)
        s.link_id = link_id
        s.sign_outgoing = sign_outgoing
        if initial_timestamp is None:
            initial_timestamp = signing_timestamp(self._wall_clock())
        s.timestamp = max(s.timestamp, initial_timestamp)
        self._unsigned_batches = bool(allow_unsigned is not None and allow_unsigned(_BATCH_ID))
        if allow_unsigned is None:
            s.allow_unsigned_callback = None
        else:
            cb, stats = allow_unsigned, self.stats

            def accept(_mav: Any, msgid: int) -> bool:
                ok = bool(cb(msgid))
                stats["unsigned_accepted"] += ok
                return ok

            s.allow_unsigned_callback = accept

    def _check_signature(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """pymavlink's check, but the signature is verified before the frame's timestamp is taken:
        pymavlink records the timestamp first, so one forged frame stamped in the future would make
        every real frame of that sender look replayed."""
        key = self.mav.signing.secret_key
        if key is None:
            return False
        h = hashlib.sha256()
        h.update(key)
        h.update(msgbuf[:-6])
        if h.digest()[:6] != bytes(msgbuf[-6:]):
            return False
        return bool(self._stock_check(msgbuf, src_system, src_component))

    def disable_signing(self) -> None:
        """Neither sign nor check signatures any more (counters are kept)."""
        s = self.mav.signing
        s.secret_key = None
        s.sign_outgoing = False
        s.allow_unsigned_callback = None
        self._unsigned_batches = True

    @property
    def signing_enabled(self) -> bool:
        return self.mav.signing.secret_key is not None

    # -- encode ----------------------------------------------------------------------------------

    def encode(self, msg: Any) -> bytes:
        """One MAVLink 2 frame for ``msg`` with this codec's ids and next sequence number."""
        s = self.mav.signing
        if s.sign_outgoing and s.secret_key is not None:
            # pymavlink only adds 1 per frame; keep the timestamp near real time (spec).
            s.timestamp = max(s.timestamp, signing_timestamp(self._wall_clock()))
        try:
            buf: bytes = msg.pack(self.mav)
        except (struct.error, TypeError, ValueError, OverflowError) as exc:  # a field out of range
            raise LinkError(f"cannot encode {msg.get_type()}: {exc}") from exc
        self.mav.seq = (self.mav.seq + 1) % 256
        self.stats["frames_out"] += 1
        return buf

    def next_statustext_id(self) -> int:
        """A new STATUSTEXT id (1..65535) for a multi-chunk text."""
        self._statustext_id = self._statustext_id % 65535 + 1
        return self._statustext_id

    # -- decode ----------------------------------------------------------------------------------

    def decode(self, data: bytes) -> list[Any]:
        """The good MAVLink messages in one datagram; bad data is counted, never raised.

        A datagram holds whole frames, so it is split here by the frames' length bytes and each
        frame goes to pymavlink's generated ``MAVLink.decode`` (CRC, signature, payload); the
        byte-at-a-time stream parser is for serial links and costs a third more per frame.
        """
        self.stats["datagrams"] += 1
        end = len(data)
        if end > 2 and data[0] == _V2 and end == _V2_OVERHEAD + data[1] + _SIG_EXTRA[data[2]]:
            # the usual datagram: one whole MAVLink 2 frame
            m = self._frame(bytearray(data))
            return [] if m is None else [m]
        good: list[Any] = []
        i = 0
        while i < end:
            magic = data[i]
            if magic == _V2:
                if end - i < 3:
                    self.stats["truncated"] += 1
                    break
                iflags = data[i + 2]
                size = _V2_OVERHEAD + data[i + 1] + (_SIG_LEN if iflags & _IFLAG_SIGNED else 0)
            elif magic == _V1:
                if end - i < 2:
                    self.stats["truncated"] += 1
                    break
                iflags = 0
                size = _V1_OVERHEAD + data[i + 1]
            else:  # skip to the next start marker, one bad_prefix per run of garbage
                j = i + 1
                while j < end and data[j] != _V2 and data[j] != _V1:
                    j += 1
                self.stats["bad_prefix"] += 1
                i = j
                continue
            if end - i < size:
                self.stats["truncated"] += 1
                break
            frame = bytearray(data) if size == end else bytearray(data[i : i + size])
            i += size
            if iflags & ~_IFLAG_SIGNED:
                self.stats["bad_flags"] += 1
                continue
            m = self._frame(frame)
            if m is not None:
                good.append(m)
        return good

    def decode_batch(self, data: bytes) -> BatchFields | None:
        """A datagram that is exactly one unsigned SOILPROBE_SAMPLE_BATCH frame, read in bulk:
        its fields (BatchFields), or None for anything else, which then goes to :meth:`decode`.

        The sample stream's hot path: no message object, the samples an int16 view of the
        datagram. It takes only frames :meth:`decode` would take with the same fields and
        counters (CRC with CRC_EXTRA, the signing policy for unsigned frames, the sequence
        gaps), and only batches ``msg_to_batch`` would take (count 1..115, finite rate > 0,
        finite non-zero scale); every other frame, a signed one included, is left to
        :meth:`decode`, so damaged and refused frames are counted in one place.
        tests/test_link_batch_decode.py checks the two paths agree.
        """
        if len(data) < _V2_OVERHEAD + 24:
            return None
        fs, _ = self.decode_batches(((data, None),), 0, data[5], data[6])
        return fs[0] if fs else None

    def decode_batches(self, items: Sequence[tuple[bytes, Any]], start: int, sysid: int, compid: int
                       ) -> tuple[list[BatchFields], int]:
        """:meth:`decode_batch` of the datagrams of items[start:] (datagram, sender) while each is
        a frame it takes from (``sysid``, ``compid``): their fields, and the index of the first
        datagram that is not (left unread, for decode_batch or decode). The counters and the
        sequence gaps are those of reading them one by one; what is looked up for each frame is
        looked up once for the run."""
        signing = self.mav.signing
        signed = signing.secret_key is not None  # unsigned: as pymavlink's decode with our policy
        if signed and not self._unsigned_batches:
            return [], start
        out: list[BatchFields] = []
        append, crc, unpack = out.append, crc16.mcrf4xx, _FRAME_HEAD.unpack_from
        key = (sysid, compid)
        last = self._last_seq.get(key)
        lost = 0
        i, n = start, len(items)
        while i < n:
            data = items[i][0]
            size = len(data)
            if size < _V2_OVERHEAD + 24:
                break
            # the header and the payload's head in one call (the samples follow)
            (magic, plen, incompat, _compat, fseq, fsys, fcomp, id_lo, id_hi, t_us, rate, scale, seq,
             sensor, flags, count) = unpack(data)  # fmt: skip
            if (magic != _V2 or incompat != 0 or size != plen + _V2_OVERHEAD or plen > _BATCH_MAX
                    or id_lo | id_hi << 16 != _BATCH_ID or fsys != sysid or fcomp != compid):  # fmt: skip
                break
            end = _HDR + plen
            mv = memoryview(data)
            if crc(_BATCH_CRC_EXTRA, crc(mv[1:end])) != data[end] | data[end + 1] << 8:
                break
            # finite rate > 0, finite non-zero scale (comparisons with NaN are false)
            if not (1 <= count <= _BATCH_COUNT and 0.0 < rate < _INF and -_INF < scale < _INF
                    and scale != 0):  # fmt: skip
                break
            if last is not None:
                gap = (fseq - last - 1) % 256
                if gap < 128:  # a larger one is more likely a restart or reordering
                    lost += gap
            last = fseq
            if 24 + 2 * count <= plen:
                samples = np.frombuffer(data, _INT16_LE, count, _HDR + 24)
            else:  # MAVLink 2 cut the payload's trailing zero bytes: put them back
                samples = np.frombuffer(bytes(mv[_HDR + 24 : end]) + bytes(24 + 2 * count - plen),
                                        _INT16_LE)  # fmt: skip
            append((sysid, compid, sensor, flags, t_us, rate, scale, seq, samples))
            i += 1
        k = i - start
        if k and last is not None:  # (last: the run's last frame's)
            stats = self.stats
            if signed:
                stats["unsigned_accepted"] += k
                signing.unsigned_count += k
            stats["datagrams"] += k
            stats["frames_in"] += k
            stats["lost_frames"] += lost
            self._last_seq[key] = last
        return out, i

    def _frame(self, frame: bytearray) -> Any | None:
        """One whole frame through pymavlink's decode: the message, or None (counted)."""
        try:
            m = self.mav.decode(frame)
        except dialect.MAVError as exc:
            self._count_bad(str(exc.message), frame)
            return None
        if m.get_msgId() == dialect.MAVLINK_MSG_ID_UNKNOWN:
            self.stats["unknown_id"] += 1
            return None
        self._count_seq(m)
        self.stats["frames_in"] += 1
        return m

    def _count_seq(self, m: Any) -> None:
        h = m._header
        key = (h.srcSystem, h.srcComponent)
        last = self._last_seq.get(key)
        if last is not None:
            gap = (h.seq - last - 1) % 256
            # A large "gap" is more likely a restart or reordering than 200 lost frames.
            if gap < 128:
                self.stats["lost_frames"] += gap
        self._last_seq[key] = h.seq

    def _count_bad(self, reason: str, data: bytes | bytearray) -> None:
        if "Invalid signature" in reason:
            signed = len(data) > 2 and data[0] == dialect.PROTOCOL_MARKER_V2 and data[2] & 1
            self.stats["bad_signature" if signed else "unsigned"] += 1
            return
        for text, key in _REASONS:
            if text in reason:
                self.stats[key] += 1
                return
        self.stats["bad_other"] += 1
        log.debug("bad MAVLink data: %s", reason)

    def signing_counters(self) -> dict[str, int]:
        """pymavlink's own signing counters (goodsig, badsig, unsigned accepted, rejected)."""
        s = self.mav.signing
        return {
            "goodsig": s.goodsig_count, "badsig": s.badsig_count,
            "unsigned_accepted": s.unsigned_count, "rejected": s.reject_count,
        }  # fmt: skip
