"""Every message of a ROS recording, as it is (``paddysim detect --write-mcap`` keeps them).

:func:`input_records` returns the messages of an MCAP file or a rosbag2 recording as
:class:`detector.io.mcap_writer.RawRecord` (schema and encoded bytes untouched, log times
kept) and its metadata records; other formats have none (the writer then re-encodes the
trace).  A rosbag2 topic without a stored message definition (sqlite3 bags before ROS 2
Iron) gets the ROS 2 Humble definition of its type from the ``rosbags`` typestore.
"""

from __future__ import annotations

import os
from pathlib import Path

from detector.io.checks import ReadError
from detector.io.mcap_writer import RawRecord

#: Formats whose messages can be kept.
ROS_FORMATS = ("mcap", "rosbag2")


def _mcap_records(p: Path) -> tuple[list[RawRecord], dict[str, dict[str, str]]]:
    from detector.io.mcap_reader import CORRUPT_MCAP_ERRORS, corrupt_error, open_mcap

    out: list[RawRecord] = []
    with open_mcap(p) as f:
        try:
            for schema, channel, message in f.reader.iter_messages(log_time_order=True):
                out.append(
                    RawRecord(
                        ns=message.log_time,
                        publish_ns=message.publish_time,
                        topic=channel.topic,
                        schema=schema.name if schema is not None else "",
                        schema_encoding=schema.encoding if schema is not None else "",
                        schema_data=bytes(schema.data) if schema is not None else b"",
                        message_encoding=channel.message_encoding,
                        data=bytes(message.data),
                    )
                )
            metadata = {m.name: dict(m.metadata) for m in f.reader.iter_metadata()}
        except CORRUPT_MCAP_ERRORS as exc:
            raise corrupt_error(p.name, exc) from exc
    return out, metadata


def _rosbag2_records(p: Path) -> tuple[list[RawRecord], dict[str, dict[str, str]]]:
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_typestore

    from detector.io.rosbag_reader import one_line, open_any_reader

    humble = get_typestore(Stores.ROS2_HUMBLE)
    reader = open_any_reader(p)
    out: list[RawRecord] = []
    try:
        with reader:
            schemas = {}
            for c in reader.connections:
                fmt = c.msgdef.format
                if fmt == MessageDefinitionFormat.MSG:
                    schemas[c.id] = ("ros2msg", c.msgdef.data)
                elif fmt == MessageDefinitionFormat.IDL:
                    schemas[c.id] = ("ros2idl", c.msgdef.data)
                else:
                    schemas[c.id] = ("ros2msg", humble.generate_msgdef(c.msgtype, ros_version=2)[0])
            for conn, ns, raw in reader.messages():
                encoding, text = schemas[conn.id]
                out.append(
                    RawRecord(
                        ns=int(ns),
                        topic=conn.topic,
                        schema=conn.msgtype,
                        schema_encoding=encoding,
                        schema_data=text.encode(),
                        message_encoding="cdr",
                        data=bytes(raw),
                    )
                )
    except ReadError:
        raise
    except Exception as exc:
        raise ReadError(f"{p.name}: cannot copy its messages ({one_line(exc)})") from None
    return out, {}


def input_records(
    path: str | os.PathLike[str], fmt: str
) -> tuple[list[RawRecord] | None, dict[str, dict[str, str]]]:
    """The messages and metadata records of a recording in ``fmt`` (a format name of
    :func:`detector.io.read_trace`, already resolved from "auto"); (None, {}) for a
    format without topics."""
    p = Path(path)
    if fmt == "mcap":
        return _mcap_records(p)
    if fmt == "rosbag2":
        return _rosbag2_records(p)
    return None, {}
