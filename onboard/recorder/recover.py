"""Salvage a recording cut short by a crash: every complete chunk into a new, finished file."""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import Channel, Message, Schema

from onboard.recorder import topics
from onboard.recorder.writer import new_writer

#: What reading stops at in a cut or damaged file (a cut inside a chunk ends in struct.error).
_CUT = (McapError, struct.error, ValueError, RuntimeError, EOFError, KeyError, IndexError)


@dataclass(frozen=True, slots=True)
class Salvage:
    """The readable part of a damaged file: its messages in file order, its metadata records and
    why reading stopped ("" if it reached the end)."""

    messages: tuple[tuple[Schema | None, Channel, Message], ...]
    metadata: tuple[tuple[str, dict[str, str]], ...]
    stopped_by: str


def _why(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def salvage(data: bytes) -> Salvage:
    """Read what can be read: messages of every complete chunk whose CRC checks (the
    non-seeking reader in file order; log-time order would return nothing at a cut end)."""
    messages = []
    stopped_by = ""
    try:
        reader = NonSeekingReader(io.BytesIO(data), validate_crcs=True)
        for item in reader.iter_messages(log_time_order=False):
            messages.append(item)
    except _CUT as e:
        stopped_by = _why(e)
    metadata = []
    try:
        for m in NonSeekingReader(io.BytesIO(data)).iter_metadata():
            metadata.append((m.name, dict(m.metadata)))
    except _CUT:
        pass  # the cut is already reported by the message pass
    return Salvage(tuple(messages), tuple(metadata), stopped_by)


def write_salvage(dest: BinaryIO, found: Salvage, source_name: str) -> None:
    """Write the salvaged messages as a finished file, with a metadata record naming the source."""
    w = new_writer(dest)
    w.start(profile=topics.PROFILE, library="soilprobe")
    for name, md in found.metadata:
        if name != topics.RECOVERY_METADATA_NAME:
            w.add_metadata(name, md)
    w.add_metadata(topics.RECOVERY_METADATA_NAME, {
        "source": source_name, "messages": str(len(found.messages)),
        "stopped_by": found.stopped_by or "end of file"})
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    for schema, channel, msg in found.messages:
        if schema is not None and schema.id not in schema_ids:
            schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channel_ids:
            channel_ids[channel.id] = w.register_channel(
                channel.topic, channel.message_encoding,
                schema_ids.get(channel.schema_id, 0), dict(channel.metadata))
        w.add_message(channel_ids[channel.id], log_time=msg.log_time, data=msg.data,
                      publish_time=msg.publish_time, sequence=msg.sequence)
    w.finish()  # type: ignore[no-untyped-call]
