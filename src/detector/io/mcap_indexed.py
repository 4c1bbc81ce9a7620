"""Read the messages of some topics of an MCAP file through its message indexes.

The ``mcap`` library's seeking reader skips the chunks that hold none of the wanted
topics, but inside a chunk it parses every record, field by field in Python.  A trial
file interleaves its few sensor messages with seven ground-truth topics (7 in 8 of the
records), so reading a trace parsed eight records for each one it kept.  The MCAP
writer stores, after each chunk, a message index per channel: (log time, offset) of each
of its messages in the decompressed chunk (MCAP specification, "Message Index").
:func:`indexed_messages` decompresses a chunk (its CRC checked), reads the wanted
channels' indexes and parses only their message records.

Order: that of ``mcap``'s reader in log-time order, exactly: by log time, then by the
chunk's position in the file, then by the record's position in the chunk (also for
chunks that overlap in time).  A file without message indexes returns None: the caller
uses the library's reader.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import McapReader
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

#: A message record's fields after its opcode and length: channel id, sequence, log
#: time, publish time (MCAP specification, "Message").
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")


def indexed_messages(
    reader: McapReader, stream: io.BufferedIOBase, topics: Iterable[str]
) -> Iterator[tuple[Schema | None, Channel, Message]] | None:
    """``(schema, channel, message)`` of ``topics`` in log-time order, read through the
    message indexes of ``stream`` (the file ``reader`` reads); None when the file has
    no summary, no chunk index or a chunk without message indexes (read it with
    ``reader.iter_messages``)."""
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        return None
    if any(not ci.message_index_offsets for ci in summary.chunk_indexes):
        return None
    wanted = {cid for cid, ch in summary.channels.items() if ch.topic in set(topics)}
    return _messages(summary, stream, wanted)


def _messages(
    summary: Summary, stream: io.BufferedIOBase, wanted: set[int]
) -> Iterator[tuple[Schema | None, Channel, Message]]:
    found: list[tuple[int, int, int, Message]] = []
    for ci in summary.chunk_indexes:
        channels = [cid for cid in ci.message_index_offsets if cid in wanted]
        if not channels:
            continue
        stream.seek(ci.chunk_start_offset + 1 + 8)  # past the chunk's opcode and length
        chunk = Chunk.read(ReadDataStream(stream))
        data_stream, length = get_chunk_data_stream(chunk, validate_crc=True)
        data = data_stream.read(length)
        for cid in channels:
            stream.seek(ci.message_index_offsets[cid] + 1 + 8)
            index = MessageIndex.read(ReadDataStream(stream))
            for _log_time, offset in index.records:
                message = _message(data, offset)
                found.append((message.log_time, ci.chunk_start_offset, offset, message))
    found.sort(key=lambda item: item[:3])
    for _t, _chunk, _offset, message in found:
        channel = summary.channels[message.channel_id]
        schema = summary.schemas.get(channel.schema_id) if channel.schema_id else None
        yield schema, channel, message


def _message(data: bytes, offset: int) -> Message:
    """The message record at ``offset`` of a decompressed chunk."""
    opcode, length, channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(
        data, offset
    )
    start = offset + _MESSAGE_HEAD.size
    end = offset + 1 + 8 + length
    if opcode != Opcode.MESSAGE or end > len(data) or length < _MESSAGE_HEAD.size - 9:
        raise ValueError(f"message index points at no message record (offset {offset})")
    return Message(
        channel_id=channel_id,
        sequence=sequence,
        log_time=log_time,
        publish_time=publish_time,
        data=data[start:end],
    )
