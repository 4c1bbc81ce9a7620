"""An MCAP file's chunk records, read fast: a topic's messages through the message
indexes, and every record's bounds by its header.

The ``mcap`` library's seeking reader skips the chunks that hold none of the wanted
topics, but inside a chunk it parses every record, field by field in Python.  A trial
file interleaves its few sensor messages with seven ground-truth topics (7 in 8 of the
records), so reading a trace parsed eight records for each one it kept.  The MCAP
writer stores, after each chunk, a message index per channel: (log time, offset) of each
of its messages in the decompressed chunk (MCAP specification, "Message Index").
:class:`IndexedReader` is the library's seeking reader whose log-time-ordered reads of
some topics decompress a chunk (its CRC checked), read the wanted channels' indexes and
parse only their message records (:func:`indexed_messages`); the library decodes them
(``iter_decoded_messages``) as it decodes its own.  :func:`chunk_records` walks a chunk's
records by their headers, for the integrity check.

Order: that of the library's reader in log-time order, exactly: by log time, then by the
chunk's position in the file, then by the record's position in the chunk (also for
chunks that overlap in time).  A file without message indexes, or a read with time bounds
or in reverse, is left to the library's reader.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterable, Iterator
from typing import IO, Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

#: A chunk record's header: opcode, length (MCAP specification, "Records").
_RECORD_HEAD = struct.Struct("<BQ")
#: A message record: its header, then channel id, sequence, log time, publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - _RECORD_HEAD.size  # bytes before the payload
_LOG_TIME = struct.Struct("<Q")
_LOG_TIME_AT = 2 + 4  # a message's log time, bytes after its header

MessageTuple = tuple[Schema | None, Channel, Message]


def _chunk_data(chunk: Chunk, validate_crc: bool) -> bytes:
    stream, length = get_chunk_data_stream(chunk, validate_crc=validate_crc)
    return stream.read(length)


def indexed_messages(
    summary: Summary | None, stream: IO[bytes], topics: Iterable[str], *, validate_crc: bool
) -> Iterator[MessageTuple] | None:
    """``(schema, channel, message)`` of ``topics`` in log-time order, read through the
    message indexes of the file ``stream`` (``summary`` its summary); None when it has no
    summary, no chunk index or a chunk without message indexes."""
    if summary is None or not summary.chunk_indexes:
        return None
    if any(not ci.message_index_offsets for ci in summary.chunk_indexes):
        return None
    names = set(topics)
    wanted = {cid for cid, ch in summary.channels.items() if ch.topic in names}
    return _messages(summary, stream, wanted, validate_crc)


def _messages(
    summary: Summary, stream: IO[bytes], wanted: set[int], validate_crc: bool
) -> Iterator[MessageTuple]:
    found: list[tuple[int, int, int, Message]] = []
    for ci in summary.chunk_indexes:
        channels = [cid for cid in ci.message_index_offsets if cid in wanted]
        if not channels:
            continue
        stream.seek(ci.chunk_start_offset + _RECORD_HEAD.size)
        data = _chunk_data(Chunk.read(ReadDataStream(stream)), validate_crc)
        for cid in channels:
            stream.seek(ci.message_index_offsets[cid] + _RECORD_HEAD.size)
            for _log_time, offset in MessageIndex.read(ReadDataStream(stream)).records:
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
    end = offset + _RECORD_HEAD.size + length
    if opcode != Opcode.MESSAGE or end > len(data) or length < _MESSAGE_FIELDS:
        raise ValueError(f"message index points at no message record (offset {offset})")
    return Message(
        channel_id=channel_id,
        sequence=sequence,
        log_time=log_time,
        publish_time=publish_time,
        data=data[offset + _MESSAGE_HEAD.size : end],
    )


class IndexedReader(SeekingReader):
    """The ``mcap`` library's seeking reader, its log-time-ordered reads of named topics
    (no time bounds, not reversed) through the message indexes when the file has them;
    every other read, and decoding, is the library's."""

    def __init__(
        self, stream: IO[bytes], *, validate_crcs: bool, decoder_factories: Iterable[Any]
    ) -> None:
        super().__init__(stream, validate_crcs=validate_crcs, decoder_factories=decoder_factories)
        self._file, self._check_crcs = stream, validate_crcs

    def iter_messages(  # type: ignore[override]
        self,
        topics: Iterable[str] | str | None = None,
        *args: Any,
        log_time_order: bool = True,
        reverse: bool = False,
        **bounds: Any,
    ) -> Iterator[MessageTuple]:
        """As the library's (the same arguments and messages, in the same order)."""
        found = None
        plain = not args and log_time_order and not reverse
        if plain and topics is not None and all(v is None for v in bounds.values()):
            names = [topics] if isinstance(topics, str) else list(topics)
            found = indexed_messages(
                self.get_summary(), self._file, names, validate_crc=self._check_crcs
            )
        if found is None:
            return super().iter_messages(
                topics, *args, log_time_order=log_time_order, reverse=reverse, **bounds
            )
        return found


def chunk_records(chunk: Chunk) -> Iterator[Schema | Channel | int]:
    """The records of a chunk, decompressed with its CRC checked: its schemas and
    channels (parsed by the ``mcap`` library) and, for each message, its log time, ns
    (the rest of a message is not parsed: a verification reads every record's bounds,
    not its payload).  ValueError when a record runs past the chunk's end."""
    data = _chunk_data(chunk, validate_crc=True)
    length, pos = len(data), 0
    while pos < length:
        if pos + _RECORD_HEAD.size > length:
            raise ValueError(f"chunk record header past the chunk's end (offset {pos})")
        opcode, size = _RECORD_HEAD.unpack_from(data, pos)
        body, end = pos + _RECORD_HEAD.size, pos + _RECORD_HEAD.size + size
        if end > length:
            raise ValueError(f"chunk record of {size} bytes past the chunk's end (offset {pos})")
        if opcode == Opcode.MESSAGE:
            if size < _MESSAGE_FIELDS:
                raise ValueError(f"message record of {size} bytes (offset {pos})")
            yield _LOG_TIME.unpack_from(data, body + _LOG_TIME_AT)[0]
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            fields = ReadDataStream(io.BytesIO(data[body:end]))
            yield Schema.read(fields) if opcode == Opcode.SCHEMA else Channel.read(fields)
        pos = end
