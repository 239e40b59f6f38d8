"""The service's two MAVLink links (probe and GCS) and where each outgoing message goes.

Two sockets: the probe link (the board sends batches there; forwarded commands go back to the
board's address) and the GCS link (reports, heartbeat and figures go to the configured GCS
addresses, or to every peer seen if none is configured; answers go to whoever asked). One socket
(``shared``): both links are the same transport and codec, e.g. behind mavlink-router.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.link.transport import Addr, Transport

#: COMMAND_LONG senders remembered for routing the board's COMMAND_ACK back.
_MAX_ROUTES = 32
#: Commands the GCS link refuses unsigned (or badly signed) once a key is set.
SIGNED_ONLY = frozenset({dialect.MAVLINK_MSG_ID_PARAM_SET, dialect.MAVLINK_MSG_ID_COMMAND_LONG,
                         dialect.MAVLINK_MSG_ID_COMMAND_INT})  # fmt: skip
SAMPLE_IDS = frozenset({dialect.MAVLINK_MSG_ID_SOILPROBE_SAMPLE_BATCH,
                        dialect.MAVLINK_MSG_ID_HIGHRES_IMU})  # fmt: skip


def make_codecs(system_id: int, component_id: int, key: bytes | None, require_signed_samples: bool,
                shared: bool) -> tuple[MavCodec, MavCodec]:  # fmt: skip
    """(probe codec, GCS codec): the same object when ``shared``. With a key, the GCS side refuses
    unsigned PARAM_SET/COMMAND_LONG/COMMAND_INT and the probe side, with
    ``require_signed_samples``, unsigned samples; everything else may come unsigned."""

    def gcs_policy(msgid: int) -> bool:
        return msgid not in SIGNED_ONLY

    def probe_policy(msgid: int) -> bool:
        return not require_signed_samples

    def shared_policy(msgid: int) -> bool:
        return gcs_policy(msgid) and (msgid not in SAMPLE_IDS or not require_signed_samples)

    if shared:
        codec = MavCodec(system_id, component_id, key, allow_unsigned=shared_policy)
        return codec, codec
    return (MavCodec(system_id, component_id, key, allow_unsigned=probe_policy),
            MavCodec(system_id, component_id, key, allow_unsigned=gcs_policy))  # fmt: skip


class Links:
    """Probe and GCS transports with their codecs; ``gcs`` the fixed GCS addresses (may be empty)."""

    def __init__(self, probe: Transport, gcs_transport: Transport | None, probe_codec: MavCodec,
                 gcs_codec: MavCodec, gcs: tuple[Addr, ...]) -> None:  # fmt: skip
        self.probe = probe
        self.gcs_transport = gcs_transport if gcs_transport is not None else probe
        self.shared = self.gcs_transport is probe
        self.probe_codec = probe_codec
        self.gcs_codec = gcs_codec
        self.gcs = gcs
        self.board_addr: Addr | None = None
        self._routes: OrderedDict[tuple[int, int], Addr] = OrderedDict()

    def to_gcs(self, msgs: list[Any]) -> None:
        """Encode and send to every configured GCS address (none configured: every peer seen)."""
        for msg in msgs:
            data = self.gcs_codec.encode(msg)
            if self.gcs:
                for addr in self.gcs:
                    self.gcs_transport.send(data, addr)
            else:
                self.gcs_transport.send(data, None)

    def reply(self, msgs: list[Any], addr: Addr) -> None:
        """Encode and send to the one peer that asked (on the GCS link)."""
        for msg in msgs:
            self.gcs_transport.send(self.gcs_codec.encode(msg), addr)

    def to_board(self, msgs: list[Any]) -> bool:
        """Encode and send to the board; False if no board has been heard yet."""
        if self.board_addr is None:
            return False
        for msg in msgs:
            self.probe.send(self.probe_codec.encode(msg), self.board_addr)
        return True

    def forward_to_board(self, msg: Any, sender: Addr) -> bool:
        """Pass a GCS frame to the board unchanged (its source ids and signature stay the GCS's),
        remembering the sender for the board's answer; False if no board has been heard yet."""
        if self.board_addr is None:
            return False
        key = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        self._routes[key] = sender
        self._routes.move_to_end(key)
        while len(self._routes) > _MAX_ROUTES:
            self._routes.popitem(last=False)
        self.probe.send(bytes(msg.get_msgbuf()), self.board_addr)
        return True

    def forward_to_gcs(self, msg: Any) -> None:
        """Pass a board frame (a COMMAND_ACK) unchanged to the GCS peer it is addressed to (the one
        whose command was forwarded), else to every GCS address."""
        key = (int(getattr(msg, "target_system", 0)), int(getattr(msg, "target_component", 0)))
        data = bytes(msg.get_msgbuf())
        addr = self._routes.get(key)
        if addr is not None:
            self.gcs_transport.send(data, addr)
        elif self.gcs:
            for a in self.gcs:
                self.gcs_transport.send(data, a)
        else:
            self.gcs_transport.send(data, None)
