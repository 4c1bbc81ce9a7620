"""Fast CDR decoders for the fixed-layout ROS 2 messages a trace and its ground truth are
read from: ``sensor_msgs/msg/Imu``, ``std_msgs/msg/Float64``,
``geometry_msgs/msg/WrenchStamped``, ``nav_msgs/msg/Odometry`` and
``sensor_msgs/msg/JointState``.

``mcap_ros2``'s dynamic decoder walks the message definition field by field in Python
(about 65 us per Imu message); reading a trial's trace and ground truth was most of the
cost of scoring it.  Once their strings' and sequences' lengths are read these messages
have a fixed layout, so each is a few ``struct.unpack_from`` calls (the inverse of
:mod:`detector.io.cdr_fixed`'s encoders).  The decoded messages have the attributes of
``mcap_ros2``'s (``msg.header.stamp.sec``, ``msg.linear_acceleration.x``,
``msg.orientation_covariance[0]``, ...) with the same values, bit for bit
(``tests/test_cdr_fixed_decode.py`` checks every message of a trial file).

Only little-endian plain CDR (encapsulation kind 0x0001, what ROS 2 writes) whose size is
that of the layout (plus at most 7 bytes of end padding, as some middlewares write) is
decoded here; any other message goes to ``mcap_ros2``'s decoder, so a malformed message
fails as it did before.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory as DynamicDecoderFactory

#: The CDR little-endian encapsulation kind (the first two bytes of a message).
_CDR_LE = b"\x00\x01"
_BODY = 4  # bytes of the encapsulation header; offsets below count from its end
_STAMP = struct.Struct("<iI")
_UINT32 = struct.Struct("<I")
_MAX_END_PADDING = 7  # bytes a middleware may append after the last field

Decoder = Callable[[bytes | memoryview], Any]


class _Layout(Exception):
    """The message is not the fixed layout (it goes to the dynamic decoder)."""


def _string(data: bytes | memoryview, offset: int) -> tuple[str, int]:
    """The CDR string at body ``offset`` (aligned to 4): its text and the offset after."""
    offset += -offset % 4
    start = _BODY + offset + 4
    if start > len(data):
        raise _Layout
    (n,) = _UINT32.unpack_from(data, _BODY + offset)
    end = start + n
    if n == 0 or end > len(data):
        raise _Layout
    return bytes(data[start : end - 1]).decode("utf-8"), offset + 4 + n


def _header(data: bytes | memoryview) -> tuple[SimpleNamespace, int]:
    """The ``std_msgs/Header`` at body offset 0 and the offset after it."""
    if len(data) < _BODY + 12:
        raise _Layout
    sec, nanosec = _STAMP.unpack_from(data, _BODY)
    frame_id, offset = _string(data, 8)
    return SimpleNamespace(
        stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id=frame_id
    ), offset


def _check_end(data: bytes | memoryview, end: int) -> None:
    """The message ends at byte ``end``, or at most :data:`_MAX_END_PADDING` after it."""
    if not end <= len(data) <= end + _MAX_END_PADDING:
        raise _Layout


def _doubles(data: bytes | memoryview, layout: struct.Struct, offset: int) -> tuple[float, ...]:
    """``layout``'s doubles at body ``offset`` (aligned to 8), the message's last field."""
    offset += -offset % 8
    _check_end(data, _BODY + offset + layout.size)
    return layout.unpack_from(data, _BODY + offset)


def _xyz(v: tuple[float, ...], i: int) -> SimpleNamespace:
    return SimpleNamespace(x=v[i], y=v[i + 1], z=v[i + 2])


def _xyzw(v: tuple[float, ...], i: int) -> SimpleNamespace:
    return SimpleNamespace(x=v[i], y=v[i + 1], z=v[i + 2], w=v[i + 3])


_IMU = struct.Struct("<37d")
_ODOM = struct.Struct("<85d")
_WRENCH = struct.Struct("<6d")
_FLOAT64 = struct.Struct("<d")


def _imu(data: bytes | memoryview) -> SimpleNamespace:
    header, offset = _header(data)
    v = _doubles(data, _IMU, offset)
    return SimpleNamespace(
        header=header,
        orientation=_xyzw(v, 0),
        orientation_covariance=list(v[4:13]),
        angular_velocity=_xyz(v, 13),
        angular_velocity_covariance=list(v[16:25]),
        linear_acceleration=_xyz(v, 25),
        linear_acceleration_covariance=list(v[28:37]),
    )


def _odometry(data: bytes | memoryview) -> SimpleNamespace:
    header, offset = _header(data)
    child_frame_id, offset = _string(data, offset)
    v = _doubles(data, _ODOM, offset)
    pose = SimpleNamespace(position=_xyz(v, 0), orientation=_xyzw(v, 3))
    twist = SimpleNamespace(linear=_xyz(v, 43), angular=_xyz(v, 46))
    return SimpleNamespace(
        header=header,
        child_frame_id=child_frame_id,
        pose=SimpleNamespace(pose=pose, covariance=list(v[7:43])),
        twist=SimpleNamespace(twist=twist, covariance=list(v[49:85])),
    )


def _wrench_stamped(data: bytes | memoryview) -> SimpleNamespace:
    header, offset = _header(data)
    v = _doubles(data, _WRENCH, offset)
    return SimpleNamespace(
        header=header, wrench=SimpleNamespace(force=_xyz(v, 0), torque=_xyz(v, 3))
    )


def _float64(data: bytes | memoryview) -> SimpleNamespace:
    return SimpleNamespace(data=_doubles(data, _FLOAT64, 0)[0])


def _count(data: bytes | memoryview, offset: int) -> tuple[int, int]:
    """A sequence's uint32 length at body ``offset`` (aligned to 4) and the offset after."""
    offset += -offset % 4
    if _BODY + offset + 4 > len(data):
        raise _Layout
    return _UINT32.unpack_from(data, _BODY + offset)[0], offset + 4


def _joint_state(data: bytes | memoryview) -> SimpleNamespace:
    """``sensor_msgs/msg/JointState``: its header, ``name`` and three float64 sequences
    (each double aligned to 8; an empty sequence has no padding after its count)."""
    header, offset = _header(data)
    n, offset = _count(data, offset)
    names = []
    for _ in range(n):
        name, offset = _string(data, offset)
        names.append(name)
    arrays = []
    for _ in range(3):
        n, offset = _count(data, offset)
        if n:
            offset += -offset % 8
            end = _BODY + offset + 8 * n
            if end > len(data):
                raise _Layout
            arrays.append(list(struct.unpack_from(f"<{n}d", data, _BODY + offset)))
            offset += 8 * n
        else:
            arrays.append([])
    _check_end(data, _BODY + offset)
    position, velocity, effort = arrays
    return SimpleNamespace(
        header=header, name=names, position=position, velocity=velocity, effort=effort
    )


#: The fixed-layout decoders, by schema name.
DECODERS: dict[str, Callable[[bytes | memoryview], SimpleNamespace]] = {
    "sensor_msgs/msg/Imu": _imu,
    "std_msgs/msg/Float64": _float64,
    "geometry_msgs/msg/WrenchStamped": _wrench_stamped,
    "nav_msgs/msg/Odometry": _odometry,
    "sensor_msgs/msg/JointState": _joint_state,
}


class FixedCdrDecoderFactory:
    """An ``mcap`` decoder factory (list it before ``mcap_ros2``'s): the fixed-layout
    decoder of a ``cdr`` channel whose ``ros2msg`` schema is one of :data:`DECODERS`,
    each message that is not that layout decoded by ``mcap_ros2``; None for any other
    channel (the next factory decodes it)."""

    def __init__(self) -> None:
        self._dynamic = DynamicDecoderFactory()

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Decoder | None:
        """The decoder of ``message_encoding`` messages of ``schema``, or None."""
        if message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
            return None
        fixed = DECODERS.get(schema.name)
        if fixed is None:
            return None
        dynamic: list[Decoder] = []

        def decode(data: bytes | memoryview) -> Any:
            if data[:2] == _CDR_LE:
                try:
                    return fixed(data)
                except (_Layout, struct.error, UnicodeDecodeError):
                    pass
            if not dynamic:  # built once, on the first message that needs it
                found = self._dynamic.decoder_for(message_encoding, schema)
                if found is None:
                    raise ValueError(f"no decoder for {schema.name}")
                dynamic.append(found)
            return dynamic[0](data)

        return decode
