"""The probe link's datagrams for the service core (no I/O): the probe's sample batches to the
stream, other senders' batches to the identity (onboard.service.identity), the board's other
messages (HIGHRES_IMU, COMMAND_ACK), and with one socket for both links the GCS's messages to
the requests.

The hot path of the service: tens of thousands of sample batches a second come this way. The
probe's batch frames in a row are read together (MavCodec.decode_batches) and go to the stream
together (onboard.service.stream.SampleStream.on_frames), in their order among the other
datagrams.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from onboard.link.codec import BatchFields
from onboard.link.control import COMPID_BOARD
from onboard.link.dialect import soilprobe as dialect
from onboard.link.transport import Addr
from onboard.samples import SampleBatch
from onboard.service.identity import Sender
from onboard.service.status import RateLimiter

if TYPE_CHECKING:
    from onboard.service.core import ServiceCore

_BATCH_MSG = dialect.MAVLink_soilprobe_sample_batch_message


class ProbeLink:
    """Takes the probe link's datagrams for ``core``."""

    def __init__(self, core: ServiceCore) -> None:
        self.core = core
        self._candidate_text = RateLimiter(core.cfg.identity.warn_period_s)

    def datagrams(self, items: Sequence[tuple[bytes, Addr]], now: float) -> None:
        """Datagrams received on the probe link (all at ``now``)."""
        core = self.core
        if core.shared:
            for data, addr in items:
                self._shared_datagram(data, addr, now)
            core.stats.datagrams_probe += len(items)
            return
        codec = core.probe_codec
        many, fast, decode = codec.decode_batches, codec.decode_batch, codec.decode
        on_frames, on_batch = core.stream.on_frames, core.stream.on_batch
        probe = core.identity.probe
        p_sys, p_comp = probe if probe is not None else (-1, -1)
        board: Addr | None = None
        i, n = 0, len(items)
        while i < n:
            if probe is not None:  # the probe's batch frames from here on, read together
                try:
                    fs, j = many(items, i, p_sys, p_comp)
                except Exception as exc:  # logged and counted in failed
                    core.failed(f"datagram from {items[i][1][0]}:{items[i][1][1]}", exc)
                    i += 1
                    continue
                if fs:
                    board, i = items[j - 1][1], j
                    try:
                        on_frames(fs, now)
                    except Exception as exc:  # logged and counted in failed
                        core.failed("probe batch frames", exc)
                    if i == n:
                        break
            data, addr = items[i]  # not one of the probe's batch frames
            i += 1
            try:
                f = fast(data)
                if f is not None:  # one valid batch frame from another sender
                    self._other_frame(f, addr, now)
                    probe = core.identity.probe
                    p_sys, p_comp = probe if probe is not None else (-1, -1)
                    continue
                for msg in decode(data):
                    if type(msg) is _BATCH_MSG:
                        h = msg._header
                        if h.srcSystem == p_sys and h.srcComponent == p_comp:
                            board = addr
                            on_batch(msg, now)
                        else:
                            self._other_batch(msg, addr, now)
                            probe = core.identity.probe
                            p_sys, p_comp = probe if probe is not None else (-1, -1)
                    else:
                        self._probe_msg(msg, addr, now)
            except Exception as exc:  # logged and counted in failed
                core.failed(f"datagram from {addr[0]}:{addr[1]}", exc)
        core.stats.datagrams_probe += len(items)
        if board is not None:
            core.board_addr = board
            core.last_probe_s = now

    def _other_batch(self, msg: Any, addr: Addr, now: float) -> None:
        """A batch from a sender that is not the probe (or before the probe is known)."""
        checked = self.core.stream.check_batch(msg, now)  # an invalid frame never counts for a sender
        if checked is not None:
            h = msg._header
            self._offer((h.srcSystem, h.srcComponent), checked, addr, now)

    def _other_frame(self, f: BatchFields, addr: Addr, now: float) -> None:
        """:meth:`_other_batch` for a batch frame read in bulk."""
        checked = self.core.stream.check_frame(f, now)
        if checked is not None:
            self._offer((f[0], f[1]), checked, addr, now)

    def _offer(self, sender: Sender, checked: tuple[SampleBatch, bool], addr: Addr, now: float) -> None:
        core = self.core
        offer = core.identity.offer(sender, *checked)
        for reason, n in offer.dropped:
            core.stream.drop(reason, n)
        if offer.confirmed:
            core.board_addr, core.last_probe_s = addr, now
            core.stream.push(offer.release)
            core.stream.release_ranges(sender)
            core.text("info", f"probe: sys {sender[0]} comp {sender[1]} "
                              f"({len(offer.release)} batches in a row)")
        elif offer.second and self._candidate_text.allow(now):  # one STATUSTEXT frame (<= 50)
            core.text("warning", f"2nd probe candidate sys {sender[0]} comp {sender[1]}: ignored")

    def _is_board(self, sender: Sender) -> bool:
        """The probe's frames; while it is not known, a board's (component 158 unless configured)."""
        identity = self.core.identity
        if identity.probe is not None:
            return sender == identity.probe
        c = identity.config
        return (c.system_id is None or sender[0] == c.system_id) and sender[1] == (
            c.component_id or COMPID_BOARD)  # fmt: skip

    def _probe_msg(self, msg: Any, addr: Addr, now: float) -> None:
        """A message on the probe link other than a sample batch."""
        core = self.core
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        from_board = self._is_board(sender)
        if from_board:
            core.board_addr, core.last_probe_s = addr, now
        kind = msg.get_type()
        if kind == "HIGHRES_IMU":
            core.stats.highres_imu += 1
            # a sample source only from a configured (system, component); IMU id: IMU_INST
            if sender == core.identity.config.fixed and core.cfg.source != "batch":
                core.stream.on_imu(msg, now)
            elif from_board and core.identity.probe is not None:
                core.stream.drop("not_batch")
            else:
                core.stats.highres_imu_ignored += 1
        elif kind == "COMMAND_ACK" and not core.shared:
            core.requests.forward_ack(msg)

    def _shared_datagram(self, data: bytes, addr: Addr, now: float) -> None:
        """One socket for both links: the probe's frames and sample messages are probe traffic,
        everything else is the GCS's."""
        core = self.core
        try:
            for msg in core.probe_codec.decode(data):
                sender = (msg.get_srcSystem(), msg.get_srcComponent())
                if type(msg) is _BATCH_MSG:
                    if sender == core.identity.probe:
                        core.board_addr, core.last_probe_s = addr, now
                        core.stream.on_batch(msg, now)
                    else:
                        self._other_batch(msg, addr, now)
                elif msg.get_type() == "HIGHRES_IMU" or self._is_board(sender):
                    self._probe_msg(msg, addr, now)
                else:
                    core.requests.on_msg(msg, addr, now)
            core.requests.count_refused(now)
        except Exception as exc:  # logged and counted in failed
            core.failed(f"datagram from {addr[0]}:{addr[1]}", exc)
