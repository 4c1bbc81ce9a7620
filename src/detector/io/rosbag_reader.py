"""Read IMU traces from rosbag2 recordings, through the ``rosbags`` library.

Reads what ``ros2 bag record`` writes: a bag **directory** (``metadata.yaml`` and one or
more split files, ``sqlite3`` storage, ROS 2 Humble's default, or ``mcap`` storage), or
a single ``.db3`` storage file.  ``rosbags.highlevel.AnyReader`` opens it, takes the
message types from the bag (a bag without them: the ROS 2 Humble typestore) and merges
the split files in log-time order; topics, the drive command and the wheel channels are
chosen and turned into the trace as for a single MCAP file
(:mod:`detector.io.ros_topics`): IMU header stamps (epoch) are the time base,
``t0_stamp_s`` the first stamp.

Every problem (a missing or unreadable ``metadata.yaml``, a split file that is missing
or truncated, a message that does not decode) raises :class:`ReadError` with one line
naming the bag and, when it is about a topic, the topic.  ``rosbags`` is an optional
dependency (``pip install paddysim[ros]``); without it the reader says so.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from detector.io import ros_topics
from detector.io.checks import DEFAULT_LIMITS, CheckLimits, Mount, ReadError
from detector.io.ros_topics import ChannelInfo
from detector.trace import ImuTrace

#: The file a rosbag2 directory is recognised by.
ROSBAG2_METADATA = "metadata.yaml"
#: The SQLite file magic (a ``.db3`` storage file starts with it).
SQLITE_MAGIC = b"SQLite format 3\x00"


def is_rosbag2(path: str | os.PathLike[str]) -> bool:
    """True for a rosbag2 directory (with ``metadata.yaml``) or a ``.db3`` file."""
    p = Path(path)
    if p.is_dir():
        return (p / ROSBAG2_METADATA).is_file()
    if p.suffix.lower() == ".db3":
        return True
    try:
        with open(p, "rb") as f:
            return f.read(len(SQLITE_MAGIC)) == SQLITE_MAGIC
    except OSError:
        return False


def one_line(exc: BaseException) -> str:
    """An exception as one short line (its type and first 200 characters)."""
    text = " ".join(str(exc).split())[:200]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def open_any_reader(p: Path) -> Any:
    """An (unopened) ``rosbags`` AnyReader of bag ``p`` (ReadError, one line)."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - depends on the environment
        raise ReadError(
            f"{p.name}: reading rosbag2 recordings needs the rosbags package "
            "(pip install 'paddysim[ros]')"
        ) from None
    if p.is_dir() and not (p / ROSBAG2_METADATA).is_file():
        raise ReadError(f"{p.name}: not a rosbag2 directory (no {ROSBAG2_METADATA})")
    try:
        return AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as exc:  # the library's own errors, missing files
        raise ReadError(f"{p.name}: cannot open the rosbag2 recording ({one_line(exc)})") from None


def rosbag_channels(reader: Any) -> list[ChannelInfo]:
    """The topics of an open ``AnyReader`` (one per topic, messages summed)."""
    counts: dict[tuple[str, str], int] = {}
    for c in reader.connections:
        key = (c.topic, c.msgtype)
        counts[key] = counts.get(key, 0) + int(c.msgcount)
    return [ChannelInfo(topic=t, schema=s, count=n) for (t, s), n in sorted(counts.items())]


def _messages(reader: Any, topics: list[str], name: str) -> Any:
    """``(topic, log time ns, decoded message, connection id)`` of ``topics``, in
    log-time order (a connection is a publisher's channel, as MCAP's channel id)."""
    connections = [c for c in reader.connections if c.topic in topics]
    topic = "?"
    try:
        for conn, log_ns, raw in reader.messages(connections=connections):
            topic = conn.topic
            yield topic, int(log_ns), reader.deserialize(raw, conn.msgtype), int(conn.id)
    except ReadError:
        raise
    except Exception as exc:  # a truncated split file, a message that does not decode
        raise ReadError(
            f"{name}: topic {topic}: truncated or corrupt rosbag2 data ({one_line(exc)})"
        ) from None


def read_rosbag2(
    path: str | os.PathLike[str],
    *,
    topic: str | None = None,
    motor_topic: str | None = None,
    wheel_topic: str | None = None,
    motor_threshold: float | None = None,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    dt: float | None = None,
    mount: Mount | None = None,
    limits: CheckLimits = DEFAULT_LIMITS,
    frame_id: str | None = None,
    channel_id: int | None = None,
) -> ImuTrace:
    """Read the IMU trace of a rosbag2 directory or ``.db3`` file (arguments as
    :func:`detector.io.mcap_reader.read_mcap`'s).

    Returns an :class:`ImuTrace` in SI units, robot axes, t in s from the first sample;
    ``meta`` has ``topic``, ``frame_id``, ``motor_topic``, ``wheel_topic``, ``format``
    (``"rosbag2"``), ``path`` and ``warnings``.  Raises :class:`ReadError` (one line).
    """
    p = Path(path)
    name = p.name
    if not p.exists():
        raise ReadError(f"no such file or directory: {p}")
    reader = open_any_reader(p)
    try:
        reader.open()
    except Exception as exc:
        raise ReadError(f"{name}: cannot open the rosbag2 recording ({one_line(exc)})") from None
    try:
        choice = ros_topics.choose_topics(
            rosbag_channels(reader),
            name=name,
            imu=topic,
            motor=motor_topic,
            wheels=wheel_topic,
            threshold=motor_threshold,
        )
        msgs = ros_topics.collect(_messages(reader, choice.topics, name), choice)
        if msgs.rows:
            msgs = ros_topics.one_publisher(msgs, choice.imu, name, frame_id, channel_id)
    finally:
        try:
            reader.close()
        except Exception:  # closing a half-read bag: nothing more to report
            pass
    return ros_topics.assemble(
        msgs,
        choice,
        name=name,
        meta={"format": "rosbag2", "path": str(p)},
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        dt=dt,
        mount=mount,
        limits=limits,
    )
