"""From ROS 2 messages to an IMU trace: which topics to read and how each becomes a channel.

Shared by the MCAP reader (:mod:`detector.io.mcap_reader`, a single ``.mcap`` file) and
the rosbag2 reader (:mod:`detector.io.rosbag_reader`, a bag directory or ``.db3`` file):
both list their channels as :class:`ChannelInfo`, pick the topics with
:func:`choose_topics`, feed the decoded messages to :func:`collect` and build the trace
with :func:`assemble`.  The decoded messages only need the ROS 2 field names (the
``mcap_ros2`` decoder's objects and the ``rosbags`` typestore's dataclasses both have them).

Topics:

- IMU (``sensor_msgs/msg/Imu``): ``imu`` given, else the only Imu topic, else ``/imu``
  among several;
- drive command: ``motor`` given, else ``/motor/command`` (``std_msgs/msg/Float64``, the
  u_m paddysim writes, used as it is), else ``/cmd_vel`` (``geometry_msgs/msg/Twist`` or
  ``TwistStamped``); without one the motor times are inferred (a warning says so).  A
  chosen command topic may be a ``std_msgs`` number or ``Bool``, a ``Twist`` /
  ``TwistStamped`` or a ``sensor_msgs/msg/JointState`` (velocity command); every one but
  paddysim's own becomes u_m = 1 while ``|value|`` exceeds the threshold (number, m/s of
  ``linear.x``, or the largest ``|velocity|`` in rad/s), else 0.  The command is held
  (zero-order) and sampled at each IMU message's log time; u_m = 0 before the first one.
- wheel channels (``sensor_msgs/msg/JointState``): ``wheels`` given, else
  ``/joint_states`` when present (:mod:`detector.io.wheel_io`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from detector.io import ros2_msgs
from detector.io.checks import DEFAULT_LIMITS, CheckLimits, Mount, RawSamples, ReadError, finalize
from detector.io.wheel_io import JOINT_STATES_TOPIC, JointStateMessages, attach_wheels
from detector.trace import FloatArray, ImuTrace

#: Topic of the motor command (std_msgs/msg/Float64, u_m), as paddysim writes it.
MOTOR_TOPIC = "/motor/command"
#: The velocity-command topic of a ROS 2 drive stack (geometry_msgs/msg/Twist).
CMD_VEL_TOPIC = "/cmd_vel"
#: The IMU topic preferred when a file has several IMU channels.
DEFAULT_IMU_TOPIC = "/imu"
#: Default threshold of "moving" on a command topic (its units: m/s, rad/s, or the number).
DEFAULT_MOTOR_THRESHOLD = 1e-3

_NS = 1e-9  # s per ns

#: std_msgs numeric and boolean types accepted as a drive command.
NUMBER_SCHEMAS = tuple(
    f"std_msgs/msg/{t}"
    for t in (
        "Float64",
        "Float32",
        "Int8",
        "Int16",
        "Int32",
        "Int64",
        "UInt8",
        "UInt16",
        "UInt32",
        "UInt64",
        "Bool",
    )
)
TWIST_SCHEMAS = ("geometry_msgs/msg/Twist", "geometry_msgs/Twist")
TWIST_STAMPED_SCHEMAS = ("geometry_msgs/msg/TwistStamped", "geometry_msgs/TwistStamped")
#: Every type a drive-command topic may have.
MOTOR_SCHEMAS = (
    *NUMBER_SCHEMAS,
    *TWIST_SCHEMAS,
    *TWIST_STAMPED_SCHEMAS,
    *ros2_msgs.JOINT_STATE_SCHEMA_NAMES,
)


@dataclass(frozen=True, kw_only=True)
class ChannelInfo:
    """One channel of a recording: topic, schema (type) name, message count (None if
    unknown), message encoding and channel id (MCAP's; 0 where the format has none)."""

    topic: str
    schema: str
    count: int | None
    encoding: str = "cdr"
    channel_id: int = 0


@dataclass(frozen=True, kw_only=True)
class TopicChoice:
    """The topics to read: IMU, drive command (None: none), wheel joint states (None)."""

    imu: str
    motor: str | None = None
    motor_schema: str = ""
    motor_raw: bool = False  # paddysim's /motor/command: the value is u_m itself
    wheels: str | None = None
    threshold: float = DEFAULT_MOTOR_THRESHOLD
    looked_for: tuple[str, ...] = ()  # the command topics searched for (for the warning)

    @property
    def topics(self) -> list[str]:
        """Every topic to decode, each once."""
        return list(dict.fromkeys(t for t in (self.imu, self.motor, self.wheels) if t))


def listing(channels: list[ChannelInfo]) -> str:
    """``topic (type), ...`` of ``channels`` for a message ("none" when empty)."""
    return ", ".join(f"{c.topic} ({c.schema})" for c in channels) or "none"


def pick_imu_topic(channels: list[ChannelInfo], topic: str | None, name: str) -> str:
    """The IMU topic of a recording ``name`` (ReadError naming file and topic when absent)."""
    imu = [c.topic for c in channels if c.schema in ros2_msgs.IMU_SCHEMA_NAMES]
    if topic is not None:
        if topic not in imu:
            raise ReadError(
                f"{name}: no sensor_msgs/msg/Imu topic {topic!r}; channels: {listing(channels)}"
            )
        return topic
    if not imu:
        raise ReadError(f"{name}: no sensor_msgs/msg/Imu channel; channels: {listing(channels)}")
    if len(imu) == 1:
        return imu[0]
    if DEFAULT_IMU_TOPIC in imu:
        return DEFAULT_IMU_TOPIC
    raise ReadError(f"{name}: several Imu channels ({', '.join(imu)}); pick one with --topic")


def choose_topics(
    channels: list[ChannelInfo],
    *,
    name: str,
    imu: str | None = None,
    motor: str | None = None,
    wheels: str | None = None,
    threshold: float | None = None,
) -> TopicChoice:
    """The topics to read (see the module docstring); ReadError (one line naming the file
    and the topic) for a given topic that is absent or of a type that cannot serve."""
    by_topic = {c.topic: c.schema for c in channels}
    imu_topic = pick_imu_topic(channels, imu, name)
    thr = DEFAULT_MOTOR_THRESHOLD if threshold is None else float(threshold)
    if not (np.isfinite(thr) and thr >= 0.0):
        raise ReadError(f"motor threshold must be a finite number >= 0, got {threshold!r}")
    motor_topic, motor_schema, raw = None, "", False
    looked_for: tuple[str, ...] = ()
    if motor is not None:
        if motor not in by_topic:
            raise ReadError(f"{name}: no motor topic {motor!r}; channels: {listing(channels)}")
        if by_topic[motor] not in MOTOR_SCHEMAS:
            raise ReadError(
                f"{name}: motor topic {motor} has type {by_topic[motor]}, not a std_msgs number "
                "or Bool, geometry_msgs/Twist or TwistStamped, or sensor_msgs/JointState"
            )
        motor_topic, motor_schema = motor, by_topic[motor]
    elif by_topic.get(MOTOR_TOPIC) == ros2_msgs.FLOAT64:
        motor_topic, motor_schema, raw = MOTOR_TOPIC, ros2_msgs.FLOAT64, True
    elif by_topic.get(CMD_VEL_TOPIC) in (*TWIST_SCHEMAS, *TWIST_STAMPED_SCHEMAS):
        motor_topic, motor_schema = CMD_VEL_TOPIC, by_topic[CMD_VEL_TOPIC]
    else:
        looked_for = (MOTOR_TOPIC, CMD_VEL_TOPIC)
    wheel_topic = None
    if wheels is not None:
        if by_topic.get(wheels) not in ros2_msgs.JOINT_STATE_SCHEMA_NAMES:
            what = "no" if wheels not in by_topic else f"type {by_topic[wheels]} for the"
            raise ReadError(
                f"{name}: {what} sensor_msgs/msg/JointState wheel topic {wheels!r}; "
                f"channels: {listing(channels)}"
            )
        wheel_topic = wheels
    elif by_topic.get(JOINT_STATES_TOPIC) in ros2_msgs.JOINT_STATE_SCHEMA_NAMES:
        wheel_topic = JOINT_STATES_TOPIC
    if wheel_topic is not None and wheel_topic == motor_topic:
        raise ReadError(f"{name}: {wheel_topic} cannot be both the motor and the wheel topic")
    return TopicChoice(
        imu=imu_topic,
        motor=motor_topic,
        motor_schema=motor_schema,
        motor_raw=raw,
        wheels=wheel_topic,
        threshold=thr,
        looked_for=looked_for,
    )


def command_level(schema: str, msg: Any) -> float:
    """The magnitude of a drive command (see :data:`MOTOR_SCHEMAS`): ``|data|`` of a
    number (a Bool: 0 or 1), ``|linear.x|`` of a Twist (m/s), the largest ``|velocity|``
    of a JointState (rad/s; 0 when it has none)."""
    if schema in TWIST_SCHEMAS:
        return abs(float(msg.linear.x))
    if schema in TWIST_STAMPED_SCHEMAS:
        return abs(float(msg.twist.linear.x))
    if schema in ros2_msgs.JOINT_STATE_SCHEMA_NAMES:
        vel = np.abs(np.asarray(msg.velocity, dtype=float))
        return float(vel.max()) if vel.size else 0.0
    return abs(float(msg.data))


def motor_value(choice: TopicChoice, msg: Any) -> float:
    """u_m of one command message: paddysim's own as it is, any other 1 when moving."""
    if choice.motor_raw:
        return float(msg.data)
    return 1.0 if command_level(choice.motor_schema, msg) > choice.threshold else 0.0


@dataclass(kw_only=True)
class ImuMessages:
    """The decoded IMU, command and wheel messages of a recording, as lists (ns, SI)."""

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


def stamp_ns(header: Any) -> int:
    """A ROS 2 ``std_msgs/Header``'s stamp, ns."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def collect(decoded: Any, choice: TopicChoice) -> ImuMessages:
    """Gather ``(topic, log time ns, message[, channel id])`` tuples of the chosen topics
    (the channel id tells publishers on one topic apart; 0 when not given)."""
    out = ImuMessages()
    for item in decoded:
        topic, log_time, msg = item[:3]
        channel_id = int(item[3]) if len(item) > 3 else 0
        if topic == choice.motor:
            out.motor_t.append(int(log_time))
            out.motor_v.append(motor_value(choice, msg))
            continue
        if topic == choice.wheels:
            out.joints.add(log_time, msg)
            continue
        if topic != choice.imu:
            continue
        out.stamps.append(stamp_ns(msg.header))
        out.log_times.append(int(log_time))
        out.publishers.append((channel_id, str(msg.header.frame_id)))
        out.frame_id = out.frame_id or msg.header.frame_id
        a, w, q = msg.linear_acceleration, msg.angular_velocity, msg.orientation
        out.rows.append([a.x, a.y, a.z, w.x, w.y, w.z])
        out.quats.append([q.x, q.y, q.z, q.w])
        if msg.orientation_covariance[0] == -1.0:
            out.orientation_valid = False
    return out


def one_publisher(
    msgs: ImuMessages, topic: str, name: str, frame_id: str | None, channel_id: int | None
) -> ImuMessages:
    """``msgs`` of one IMU publisher: the only one, or the chosen (header ``frame_id``,
    ``channel_id``); ReadError when several are interleaved and none is chosen (two
    publishers on one topic would read as one trace at twice the rate)."""
    found = list(dict.fromkeys(msgs.publishers))
    keep = [
        (c, f)
        for c, f in found
        if (frame_id is None or f == frame_id) and (channel_id is None or c == channel_id)
    ]
    described = ", ".join(f"channel {c} frame_id {f!r}" for c, f in found)
    if not keep:
        raise ReadError(f"{name}: topic {topic} has no publisher chosen; it has {described}")
    if len(keep) > 1:
        how = "--frame-id" if len({f for _, f in keep}) == len(keep) else "--channel"
        raise ReadError(
            f"{name}: topic {topic} has {len(keep)} publishers ({described}), interleaved they "
            f"are no trace; choose one with {how}"
        )
    if len(found) == 1:
        return msgs
    mask = [p == keep[0] for p in msgs.publishers]

    def pick(values: list) -> list:
        return [v for v, m in zip(values, mask, strict=True) if m]

    return replace(
        msgs,
        stamps=pick(msgs.stamps),
        log_times=pick(msgs.log_times),
        publishers=pick(msgs.publishers),
        rows=pick(msgs.rows),
        quats=pick(msgs.quats),
        frame_id=keep[0][1],
    )


def assemble(
    msgs: ImuMessages,
    choice: TopicChoice,
    *,
    name: str,
    meta: dict[str, Any],
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    dt: float | None = None,
    mount: Mount | None = None,
    limits: CheckLimits = DEFAULT_LIMITS,
) -> ImuTrace:
    """The checked trace of the collected messages (see :func:`detector.io.checks.finalize`).

    Time base: the IMU header stamps in s from the first (log times, with a warning, when
    every stamp is zero); ``t0_stamp_s`` the first stamp.  ``meta`` is added to the
    trace's (with ``topic``, ``frame_id``, ``motor_topic`` and ``wheel_topic``).
    """
    if not msgs.rows:
        raise ReadError(f"{name}: topic {choice.imu} has no messages")
    warnings: list[str] = []
    stamp_arr = np.asarray(msgs.stamps, dtype=np.int64)
    log_arr = np.asarray(msgs.log_times, dtype=np.int64)
    if not stamp_arr.any():
        warnings.append(f"{choice.imu}: header stamps are all zero; using log times")
        stamp_arr = log_arr
    data = np.asarray(msgs.rows, dtype=float)
    angles = (
        angles_from_quats(np.asarray(msgs.quats, dtype=float)) if msgs.orientation_valid else None
    )
    motor = None
    if msgs.motor_t:
        mt = np.asarray(msgs.motor_t, dtype=np.int64)
        order = np.argsort(mt, kind="stable")
        mt, mv = mt[order], np.asarray(msgs.motor_v)[order]
        idx = np.searchsorted(mt, log_arr, side="right") - 1
        motor = np.where(idx >= 0, mv[np.clip(idx, 0, None)], 0.0)
    elif choice.motor is not None:
        warnings.append(f"{name}: motor topic {choice.motor} has no messages")
    if motor is None and motor_on_s is None and motor_off_s is None and choice.looked_for:
        warnings.append(
            f"{name}: no drive-command topic ({' or '.join(choice.looked_for)}); "
            "the motor times below are inferred, not recorded (give --motor-topic or "
            "--motor-on/--motor-off)"
        )
    t_ns = stamp_arr - stamp_arr[0]
    raw = RawSamples(t=t_ns * _NS, accel=data[:, :3], gyro=data[:, 3:], angles=angles, motor=motor)
    full_meta = {"topic": choice.imu, "frame_id": msgs.frame_id, **meta}
    full_meta["motor_topic"] = choice.motor
    full_meta["wheel_topic"] = choice.wheels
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
        meta=full_meta,
    )
    if choice.wheels is None:
        return trace
    # the wheel channels on the IMU's clock (header stamps, or log times like the IMU's)
    wheels = msgs.joints.samples(int(stamp_arr[0]), use_log_time=stamp_arr is log_arr)
    t_wheels, channels = (np.zeros(0), wheels) if isinstance(wheels, str) else wheels
    source = f"{name} {choice.wheels}"
    return attach_wheels(trace, t_wheels, channels, source=source, limits=limits)


def angles_from_quats(quat_xyzw: FloatArray) -> FloatArray | None:
    """Roll, pitch, yaw (ZYX, rad) from ROS quaternions (x, y, z, w); None if invalid."""
    norms = np.linalg.norm(quat_xyzw, axis=1)
    if not np.all(np.abs(norms - 1.0) < 1e-3):
        return None
    return Rotation.from_quat(quat_xyzw).as_euler("ZYX")[:, ::-1].copy()
