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
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.reader import McapReader, make_reader
from mcap.records import Channel, Chunk, DataEnd, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from detector.io import ros2_msgs
from detector.io.checks import (
    DEFAULT_LIMITS,
    CheckLimits,
    Mount,
    RawSamples,
    ReadError,
    finalize,
)
from detector.io.json_msgs import JsonDecoderFactory
from detector.io.wheel_io import JOINT_STATES_TOPIC, JointStateMessages, attach_wheels
from detector.trace import FloatArray, ImuTrace

#: The MCAP file magic (MCAP spec, "Magic").
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Topic of the motor command (std_msgs/msg/Float64, u_m), as paddysim writes it.
MOTOR_TOPIC = "/motor/command"
#: Message encodings the reader decodes (ROS 2 CDR and JSON).
READABLE_ENCODINGS = ("cdr", "json")
#: The IMU topic preferred when a file has several IMU channels.
DEFAULT_IMU_TOPIC = "/imu"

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
        inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
        for rec in inner:
            if isinstance(rec, Schema):
                target["schemas"].setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                target["channels"].setdefault(rec.id, rec)
            elif isinstance(rec, Message):
                count += 1
                start = rec.log_time if start is None else min(start, rec.log_time)
                end = rec.log_time if end is None else max(end, rec.log_time)
    differing = [
        kind
        for kind in ("schemas", "channels")
        if any(data[kind].get(i) != rec for i, rec in summary[kind].items())
    ]
    extent = McapExtent(message_count=count, start_s=(start or 0) * _NS, end_s=(end or 0) * _NS)
    return extent, " and ".join(differing)


@dataclass(frozen=True, kw_only=True)
class ChannelInfo:
    """One channel of an MCAP file: topic, schema name, message count (None if unknown),
    message encoding and channel id."""

    topic: str
    schema: str
    count: int | None
    encoding: str = "cdr"
    channel_id: int = 0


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
        return make_reader(
            stream,
            validate_crcs=True,
            decoder_factories=[DecoderFactory(), JsonDecoderFactory()],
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


def _pick_imu_topic(channels: list[ChannelInfo], topic: str | None, name: str) -> str:
    imu = list(dict.fromkeys(c.topic for c in channels if c.schema in ros2_msgs.IMU_SCHEMA_NAMES))
    listing = ", ".join(f"{c.topic} ({c.schema})" for c in channels) or "none"
    if topic is not None:
        if topic not in imu:
            raise ReadError(f"{name}: no sensor_msgs/msg/Imu topic {topic!r}; channels: {listing}")
        return topic
    if not imu:
        raise ReadError(f"{name}: no sensor_msgs/msg/Imu channel; channels: {listing}")
    if len(imu) == 1:
        return imu[0]
    if DEFAULT_IMU_TOPIC in imu:
        return DEFAULT_IMU_TOPIC
    raise ReadError(f"{name}: several Imu channels ({', '.join(imu)}); pick one with --topic")


def _decoded(reader: McapReader, topics: list[str], name: str):
    # The CDR decoder parses the schema text on first use and, fed a corrupt one, may
    # raise anything (its own InvalidSpecification, TypeError, ...) and print to stderr.
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            yield from reader.iter_decoded_messages(topics=topics, log_time_order=True)
    except Exception as exc:
        raise _corrupt(name, exc) from exc


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def header_stamp_ns(header: Any) -> int:
    """A ROS 2 ``std_msgs/Header``'s stamp, ns."""
    return _stamp_ns(header)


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
        return _pick_imu_topic(self.channels(), topic, self.name)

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
        motor_on_s, motor_off_s: motor start/stop, s from the first IMU sample; override
            a recorded ``/motor/command``.
        dt: target sample interval, s (None: the median interval).
        mount: sensor mounting (None: the sensor axes are the robot axes).
        limits: input check limits.
        frame_id, channel_id: the IMU publisher to read when the topic has several
            (header ``frame_id``, MCAP channel id); None: the only one.

    Returns an :class:`ImuTrace` in SI units, robot axes, t in s from the first sample;
    ``meta`` has ``topic``, ``frame_id`` and ``warnings``.
    Raises :class:`ReadError` with a one-line message on any problem.
    """
    p = Path(path)
    name = p.name
    with _open_file(p) as f:
        reader = _open_reader(f, p)
        channels = _summary_channels(reader, p)
        imu_topic = _pick_imu_topic(channels, topic, name)
        _check_encodings([c for c in channels if c.topic == imu_topic], name)
        has_motor = any(c.topic == MOTOR_TOPIC and c.schema == ros2_msgs.FLOAT64 for c in channels)
        has_joints = any(
            c.topic == JOINT_STATES_TOPIC and c.schema in ros2_msgs.JOINT_STATE_SCHEMA_NAMES
            for c in channels
        )
        topics = [imu_topic] + ([MOTOR_TOPIC] if has_motor else [])
        topics += [JOINT_STATES_TOPIC] if has_joints else []
        msgs = _collect_imu(_decoded(reader, topics, name))
    if not msgs.rows:
        raise ReadError(f"{name}: topic {imu_topic} has no messages")
    msgs = _one_publisher(msgs, imu_topic, name, frame_id, channel_id)
    warnings: list[str] = []
    stamp_arr = np.asarray(msgs.stamps, dtype=np.int64)
    log_arr = np.asarray(msgs.log_times, dtype=np.int64)
    if not stamp_arr.any():
        warnings.append(f"{imu_topic}: header stamps are all zero; using log times")
        stamp_arr = log_arr
    data = np.asarray(msgs.rows, dtype=float)
    angles = _angles(np.asarray(msgs.quats, dtype=float)) if msgs.orientation_valid else None
    motor = None
    if msgs.motor_t:
        mt = np.asarray(msgs.motor_t, dtype=np.int64)
        idx = np.searchsorted(mt, log_arr, side="right") - 1
        motor = np.where(idx >= 0, np.asarray(msgs.motor_v)[np.clip(idx, 0, None)], 0.0)
    t_ns = stamp_arr - stamp_arr[0]
    raw = RawSamples(t=t_ns * _NS, accel=data[:, :3], gyro=data[:, 3:], angles=angles, motor=motor)
    trace = finalize(
        raw,
        source=name,
        t0_stamp_s=float(stamp_arr[0]) * _NS,
        dt=dt,
        mount=mount,
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        limits=limits,
        warnings=warnings,
        meta={"topic": imu_topic, "frame_id": msgs.frame_id, "format": "mcap", "path": str(p)},
    )
    if not has_joints:
        return trace
    # the wheel channels on the IMU's clock (header stamps, or log times like the IMU's)
    wheels = msgs.joints.samples(int(stamp_arr[0]), use_log_time=stamp_arr is log_arr)
    t_wheels, channels = (np.zeros(0), wheels) if isinstance(wheels, str) else wheels
    source = f"{name} {JOINT_STATES_TOPIC}"
    return attach_wheels(trace, t_wheels, channels, source=source, limits=limits)


@dataclass(kw_only=True)
class _ImuMessages:
    """The decoded IMU and motor messages of a file, as lists (ns, SI)."""

    stamps: list[int] = field(default_factory=list)
    log_times: list[int] = field(default_factory=list)
    publishers: list[tuple[int, str]] = field(default_factory=list)  # (channel id, frame_id)
    rows: list[list[float]] = field(default_factory=list)  # ax, ay, az, wx, wy, wz
    quats: list[list[float]] = field(default_factory=list)  # x, y, z, w
    orientation_valid: bool = True
    frame_id: str = ""
    motor_t: list[int] = field(default_factory=list)
    motor_v: list[float] = field(default_factory=list)
    joints: JointStateMessages = field(default_factory=JointStateMessages)


def _collect_imu(decoded: Any) -> _ImuMessages:
    """Gather ``(schema, channel, message, msg)`` tuples of the IMU and motor topics."""
    out = _ImuMessages()
    for _schema, channel, message, msg in decoded:
        if channel.topic == MOTOR_TOPIC:
            out.motor_t.append(message.log_time)
            out.motor_v.append(float(msg.data))
            continue
        if channel.topic == JOINT_STATES_TOPIC:
            out.joints.add(message.log_time, msg)
            continue
        out.stamps.append(_stamp_ns(msg.header))
        out.log_times.append(message.log_time)
        out.publishers.append((int(channel.id), str(msg.header.frame_id)))
        out.frame_id = out.frame_id or msg.header.frame_id
        a, w, q = msg.linear_acceleration, msg.angular_velocity, msg.orientation
        out.rows.append([a.x, a.y, a.z, w.x, w.y, w.z])
        out.quats.append([q.x, q.y, q.z, q.w])
        if msg.orientation_covariance[0] == -1.0:
            out.orientation_valid = False
    return out


def _check_encodings(channels: list[ChannelInfo], name: str) -> None:
    """Raise ReadError when an IMU channel's messages are in an encoding not read here."""
    for c in channels:
        if c.encoding not in READABLE_ENCODINGS:
            raise ReadError(
                f"{name}: topic {c.topic} is in the unsupported message encoding "
                f"{c.encoding!r} (readable: {', '.join(READABLE_ENCODINGS)}); convert it, "
                "e.g. with `ros2 bag convert`"
            )


def _one_publisher(
    msgs: _ImuMessages, topic: str, name: str, frame_id: str | None, channel_id: int | None
) -> _ImuMessages:
    """``msgs`` of one publisher: the only one, or the chosen (``frame_id``,
    ``channel_id``); ReadError when several are interleaved and none is chosen."""
    found = list(dict.fromkeys(msgs.publishers))
    keep = [
        (c, f)
        for c, f in found
        if (frame_id is None or f == frame_id) and (channel_id is None or c == channel_id)
    ]
    listing = ", ".join(f"channel {c} frame_id {f!r}" for c, f in found)
    if not keep:
        raise ReadError(f"{name}: topic {topic} has no publisher chosen; it has {listing}")
    if len(keep) > 1:
        how = "--frame-id" if len({f for _, f in keep}) == len(keep) else "--channel"
        raise ReadError(
            f"{name}: topic {topic} has {len(keep)} publishers ({listing}), interleaved they "
            f"are no trace; choose one with {how}"
        )
    if len(found) == 1:
        return msgs
    mask = [p == keep[0] for p in msgs.publishers]

    def pick(values: list) -> list:
        return [v for v, m in zip(values, mask, strict=True) if m]

    return _ImuMessages(
        stamps=pick(msgs.stamps),
        log_times=pick(msgs.log_times),
        publishers=pick(msgs.publishers),
        rows=pick(msgs.rows),
        quats=pick(msgs.quats),
        orientation_valid=msgs.orientation_valid,
        frame_id=keep[0][1],
        motor_t=msgs.motor_t,
        motor_v=msgs.motor_v,
        joints=msgs.joints,
    )


def _angles(quat_xyzw: FloatArray) -> FloatArray | None:
    """Roll, pitch, yaw (ZYX, rad) from ROS quaternions (x, y, z, w); None if invalid."""
    norms = np.linalg.norm(quat_xyzw, axis=1)
    if not np.all(np.abs(norms - 1.0) < 1e-3):
        return None
    return Rotation.from_quat(quat_xyzw).as_euler("ZYX")[:, ::-1].copy()
