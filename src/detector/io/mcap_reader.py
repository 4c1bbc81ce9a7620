"""Read IMU traces from ROS 2 MCAP files.

Reads any MCAP with a ``sensor_msgs/msg/Imu`` channel in ROS 2 CDR (``ros2msg`` schema,
``cdr`` message encoding), as ``ros2 bag record --storage mcap`` and
:func:`paddysim.trial.mcap_file.write_trial_mcap` write it, or in JSON (``json``
message encoding, :mod:`detector.io.json_msgs`); another encoding (protobuf, ROS 1) is
refused as unsupported, not as corrupt (a simulated trial's metadata and ground truth
are read by :mod:`paddysim.trial.mcap_file`, with :func:`open_mcap`).

Publishers: the IMU messages of one topic must come from one publisher, told apart by
MCAP channel and header ``frame_id``; messages of several are refused (interleaved,
they would read as one trace at twice the rate) unless one is chosen
(``frame_id``/``channel_id`` of :func:`read_mcap`, ``--frame-id``/``--channel`` of
``paddysim detect``).

Time base: ``ImuTrace.t`` is the IMU header stamp in s from the first IMU sample;
``t0_stamp_s`` is that first stamp (epoch for real bags, 0 for simulated trials).  When
every header stamp is zero (an unstamped driver) the log time is used instead, with a
warning.  The motor command (``/motor/command``, ``std_msgs/msg/Float64``) is held
(zero-order) and sampled at each IMU message's log time; without it, given on/off times
are used, else it is inferred (see :func:`detector.io.checks.infer_motor`).  The wheel
channels (``/joint_states``, ``sensor_msgs/msg/JointState``) are optional: see
:mod:`detector.io.wheel_io`.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.exceptions import McapError
from mcap.reader import McapReader
from mcap.records import Channel, Chunk, DataEnd, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from detector.io import ros_topics
from detector.io.cdr_fixed_decode import FixedCdrDecoderFactory
from detector.io.checks import (
    DEFAULT_LIMITS,
    CheckLimits,
    Mount,
    ReadError,
)
from detector.io.json_msgs import JsonDecoderFactory
from detector.io.mcap_chunks import IndexedReader, chunk_records
from detector.io.ros_topics import ChannelInfo
from detector.trace import ImuTrace

#: The MCAP file magic (MCAP spec, "Magic").
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Topic of the motor command (std_msgs/msg/Float64, u_m), as paddysim writes it.
MOTOR_TOPIC = ros_topics.MOTOR_TOPIC
#: Message encodings the reader decodes (ROS 2 CDR and JSON).
READABLE_ENCODINGS = ("cdr", "json")
#: The IMU topic preferred when a file has several IMU channels.
DEFAULT_IMU_TOPIC = ros_topics.DEFAULT_IMU_TOPIC

_NS = 1e-9  # s per ns
#: Files whose verification :func:`verify_mcap` remembers (a sweep's worth).
_VERIFIED_CACHE = 256

#: What the ``mcap`` library and its decoders raise on a truncated or corrupt file: its
#: own errors (CRC mismatches are ValueErrors), short reads, bad lengths and offsets
#: (struct, index and overflow errors), zstd and allocation failures of garbage sizes.
CORRUPT_MCAP_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    EOFError,
    ValueError,
    OSError,
    KeyError,
    IndexError,
    OverflowError,
    MemoryError,
    struct.error,
    zstandard.ZstdError,
)


def _corrupt(name: str, exc: BaseException) -> ReadError:
    """The one-line ReadError of a truncated or corrupt MCAP file ``name``."""
    detail = " ".join(str(exc).split())[:200]
    return ReadError(
        f"{name}: truncated or corrupt MCAP file ({type(exc).__name__}: {detail}); "
        "try `mcap recover`"
    )


@dataclass(frozen=True, kw_only=True)
class McapExtent:
    """The messages a verified MCAP file holds (from its CRC-checked data section).

    Attributes:
        message_count: messages in the file.
        start_s, end_s: log time of its first and last message, s (the file's clock;
            0 when it has no messages).
    """

    message_count: int
    start_s: float
    end_s: float

    @property
    def span_s(self) -> float:
        """Time from the first to the last message, s."""
        return self.end_s - self.start_s


def verify_mcap(path: str | os.PathLike[str]) -> McapExtent:
    """Read a whole MCAP file once and check its integrity; return what it holds.

    Checks, with the ``mcap`` library's ``validate_crcs``: the magic at both ends, every
    record length, every chunk's CRC (after decompression) and the data section's CRC
    (when the writer stored them; :mod:`detector.io.mcap_writer` does), and that the
    file ends in a footer.  The summary's schema and channel records (outside every
    CRC) must repeat those of the data section.
    Raises :class:`ReadError` (one line) on any problem.
    """
    p = Path(path)
    with _open_file(p) as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ReadError(f"{p.name}: not an MCAP file (bad magic bytes)")
        st = os.fstat(f.fileno())
        return _verified(str(p.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=_VERIFIED_CACHE)
def _verified(resolved: str, _ino: int, size: int, _mtime_ns: int) -> McapExtent:
    """:func:`verify_mcap`'s check, remembered per file version (inode, size, mtime):
    the readers of one trial (trace, metadata, ground truth) verify it once."""
    p = Path(resolved)
    with _open_file(p) as f:
        try:
            extent, mismatch = _scan(f, size)
        except CORRUPT_MCAP_ERRORS as exc:
            raise _corrupt(p.name, exc) from exc
    if mismatch:
        raise ReadError(
            f"{p.name}: corrupt MCAP file (its summary's {mismatch} differ); try `mcap recover`"
        )
    return extent


def _scan(f: IO[bytes], size: int) -> tuple[McapExtent, str]:
    """One pass over every record; (extent, "" or what of the summary differs)."""
    reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=size)
    data: dict[str, dict[int, Any]] = {"schemas": {}, "channels": {}}
    summary: dict[str, dict[int, Any]] = {"schemas": {}, "channels": {}}
    target, count, start, end = data, 0, None, None
    for record in reader.records:
        if isinstance(record, DataEnd):
            target = summary
        inner = chunk_records(record) if isinstance(record, Chunk) else [record]
        for rec in inner:
            if isinstance(rec, Schema):
                target["schemas"].setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                target["channels"].setdefault(rec.id, rec)
            elif isinstance(rec, (Message, int)):  # a chunk's messages: their log times
                t = rec.log_time if isinstance(rec, Message) else rec
                count += 1
                start = t if start is None else min(start, t)
                end = t if end is None else max(end, t)
    differing = [
        kind
        for kind in ("schemas", "channels")
        if any(data[kind].get(i) != rec for i, rec in summary[kind].items())
    ]
    extent = McapExtent(message_count=count, start_s=(start or 0) * _NS, end_s=(end or 0) * _NS)
    return extent, " and ".join(differing)


def corrupt_error(name: str, exc: BaseException) -> ReadError:
    """The one-line ReadError of a truncated or corrupt MCAP file ``name``."""
    return _corrupt(name, exc)


def _open_reader(stream: IO[bytes], path: Path) -> McapReader:
    """A reader of a verified file (:func:`verify_mcap`) that checks each chunk's CRC."""
    head = stream.read(len(MCAP_MAGIC))
    if not head:
        raise ReadError(f"{path.name}: empty file")
    if head != MCAP_MAGIC:
        raise ReadError(f"{path.name}: not an MCAP file (bad magic bytes)")
    verify_mcap(path)
    stream.seek(0)
    try:
        # the library's seeking reader, reading topics through the message indexes
        return IndexedReader(
            stream,
            validate_crcs=True,
            decoder_factories=[FixedCdrDecoderFactory(), DecoderFactory(), JsonDecoderFactory()],
        )
    except CORRUPT_MCAP_ERRORS as exc:
        raise _corrupt(path.name, exc) from exc


def _summary_channels(reader: McapReader, path: Path) -> list[ChannelInfo]:
    try:
        summary = reader.get_summary()
    except CORRUPT_MCAP_ERRORS as exc:
        raise _corrupt(path.name, exc) from exc
    if summary is None:
        raise ReadError(f"{path.name}: MCAP file has no summary section; try `mcap recover`")
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out = []
    for cid, channel in sorted(summary.channels.items()):
        schema = summary.schemas.get(channel.schema_id)
        out.append(
            ChannelInfo(
                topic=channel.topic,
                schema=schema.name if schema is not None else "",
                count=counts.get(cid),
                encoding=channel.message_encoding,
                channel_id=cid,
            )
        )
    return out


def _open_file(p: Path) -> IO[bytes]:
    try:
        return open(p, "rb")
    except OSError as exc:
        raise ReadError(f"cannot open {p}: {exc.strerror}") from exc


def _decoded(reader: McapReader, topics: list[str], name: str):
    # The CDR decoder parses the schema text on first use and, fed a corrupt one, may
    # raise anything (its own InvalidSpecification, TypeError, ...) and print to stderr.
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            yield from reader.iter_decoded_messages(topics=topics, log_time_order=True)
    except Exception as exc:
        raise _corrupt(name, exc) from exc


def header_stamp_ns(header: Any) -> int:
    """A ROS 2 ``std_msgs/Header``'s stamp, ns."""
    return ros_topics.stamp_ns(header)


@dataclass(frozen=True, kw_only=True)
class McapFile:
    """An open MCAP file whose integrity was checked (:func:`open_mcap`); every method
    raises :class:`ReadError` (one line) on a corrupt file."""

    path: Path
    reader: McapReader

    @property
    def name(self) -> str:
        """The file's name (for messages)."""
        return self.path.name

    def channels(self) -> list[ChannelInfo]:
        """The channels of the file's summary."""
        return _summary_channels(self.reader, self.path)

    def imu_topic(self, topic: str | None = None) -> str:
        """The IMU topic (as :func:`read_mcap` picks it)."""
        return ros_topics.pick_imu_topic(self.channels(), topic, self.name)

    def metadata(self, name: str) -> list[dict[str, str]]:
        """The file's metadata records called ``name``, in file order."""
        try:
            return [dict(m.metadata) for m in self.reader.iter_metadata() if m.name == name]
        except CORRUPT_MCAP_ERRORS as exc:
            raise _corrupt(self.name, exc) from exc

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        """``(topic, log time in ns, decoded message)`` of ``topics``, in log-time order."""
        for _schema, channel, message, msg in _decoded(self.reader, topics, self.name):
            yield channel.topic, message.log_time, msg


@contextlib.contextmanager
def open_mcap(path: str | os.PathLike[str]) -> Iterator[McapFile]:
    """Open ``path`` as an MCAP file after checking its integrity (:func:`verify_mcap`)."""
    p = Path(path)
    with _open_file(p) as f:
        yield McapFile(path=p, reader=_open_reader(f, p))


def read_mcap(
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
    """Read the IMU trace of a ROS 2 MCAP file.

    Args:
        path: the file.
        topic: the Imu topic (default: the only Imu channel, or ``/imu`` among several).
        motor_topic: the drive-command topic (default ``/motor/command``, else
            ``/cmd_vel``); see :mod:`detector.io.ros_topics` for the accepted types.
        wheel_topic: the wheels' JointState topic (default ``/joint_states`` if present).
        motor_threshold: "moving" threshold of a command topic (its units).
        motor_on_s, motor_off_s: motor start/stop, s from the first IMU sample; override
            a recorded command.
        dt: target sample interval, s (None: the median interval).
        mount: sensor mounting (None: the sensor axes are the robot axes).
        limits: input check limits.
        frame_id, channel_id: the IMU publisher to read when the topic has several
            (header ``frame_id``, MCAP channel id); None: the only one.

    Returns an :class:`ImuTrace` in SI units, robot axes, t in s from the first sample;
    ``meta`` has ``topic``, ``frame_id``, ``motor_topic``, ``wheel_topic`` and ``warnings``.
    Raises :class:`ReadError` with a one-line message on any problem.
    """
    p = Path(path)
    name = p.name
    with _open_file(p) as f:
        reader = _open_reader(f, p)
        channels = _summary_channels(reader, p)
        choice = ros_topics.choose_topics(
            channels,
            name=name,
            imu=topic,
            motor=motor_topic,
            wheels=wheel_topic,
            threshold=motor_threshold,
        )
        _check_encodings([c for c in channels if c.topic == choice.imu], name)
        decoded = (
            (channel.topic, message.log_time, msg, int(channel.id))
            for _schema, channel, message, msg in _decoded(reader, choice.topics, name)
        )
        msgs = ros_topics.collect(decoded, choice)
    if msgs.rows:
        msgs = ros_topics.one_publisher(msgs, choice.imu, name, frame_id, channel_id)
    return ros_topics.assemble(
        msgs,
        choice,
        name=name,
        meta={"format": "mcap", "path": str(p)},
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        dt=dt,
        mount=mount,
        limits=limits,
    )


def _check_encodings(channels: list[ChannelInfo], name: str) -> None:
    """Raise ReadError when an IMU channel's messages are in an encoding not read here."""
    for c in channels:
        if c.encoding not in READABLE_ENCODINGS:
            raise ReadError(
                f"{name}: topic {c.topic} is in the unsupported message encoding "
                f"{c.encoding!r} (readable: {', '.join(READABLE_ENCODINGS)}); convert it, "
                "e.g. with `ros2 bag convert`"
            )
