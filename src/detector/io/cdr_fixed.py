"""Fast CDR encoders for the fixed-layout ROS 2 messages our MCAP writers emit.

``mcap_ros2``'s dynamic encoder walks the message definition field by field in Python
(about 0.7 ms per ``nav_msgs/Odometry``); a trial file holds ~8 000 messages, so encoding
was most of the cost of writing one.  The messages here have a fixed layout once their
strings are known, so each is one ``struct.pack``.  The bytes are those of
``mcap_ros2``'s encoder (CDR little endian, 4-byte encapsulation header, alignment counted
after the header, strings as uint32 length incl. NUL, no trailing padding), checked
message by message in ``tests/test_recording.py``.  Types without an encoder here fall
back to ``mcap_ros2``.

:func:`encode_stamped_rows` and :func:`encode_float64_rows` encode many messages of one
topic at once from arrays (one numpy buffer, sliced): the bytes of the one-message
encoders, message by message (``tests/test_cdr_fixed.py``), without a dict per message.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from detector.io import ros2_msgs

#: CDR little-endian encapsulation header (kind 0x0001, options 0).
_HEADER = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
_UINT32 = struct.Struct("<I")
_DOUBLE = struct.Struct("<d")

Encoder = Callable[[dict[str, Any]], bytes]


def _string(value: str, offset: int) -> tuple[bytes, int]:
    """A CDR string at ``offset`` (bytes after the encapsulation header): pad to 4,
    uint32 length incl. the NUL, the UTF-8 bytes, NUL; returns the bytes and new offset."""
    data = value.encode("utf-8")
    pad = -offset % 4
    out = b"\0" * pad + _UINT32.pack(len(data) + 1) + data + b"\0"
    return out, offset + len(out)


def _header(h: dict[str, Any]) -> tuple[bytes, int]:
    """A ``std_msgs/Header`` at offset 0, then padding to 8 (the doubles that follow)."""
    stamp = h["stamp"]
    head = _STAMP.pack(int(stamp["sec"]), int(stamp["nanosec"]))
    frame, offset = _string(h["frame_id"], len(head))
    pad = -offset % 8
    return head + frame + b"\0" * pad, offset + pad


def _doubles(n: int) -> struct.Struct:
    return struct.Struct(f"<{n}d")


_IMU = _doubles(37)
_ODOM = _doubles(85)
_WRENCH = _doubles(6)


def _xyz(v: dict[str, Any]) -> tuple[float, float, float]:
    return float(v["x"]), float(v["y"]), float(v["z"])


def _xyzw(q: dict[str, Any]) -> tuple[float, float, float, float]:
    return float(q["x"]), float(q["y"]), float(q["z"]), float(q["w"])


def encode_imu(msg: dict[str, Any]) -> bytes:
    """``sensor_msgs/msg/Imu`` (a dict as :func:`detector.io.mcap_writer.imu_records`)."""
    head, _ = _header(msg["header"])
    values = (
        *_xyzw(msg["orientation"]),
        *map(float, msg["orientation_covariance"]),
        *_xyz(msg["angular_velocity"]),
        *map(float, msg["angular_velocity_covariance"]),
        *_xyz(msg["linear_acceleration"]),
        *map(float, msg["linear_acceleration_covariance"]),
    )
    return _HEADER + head + _IMU.pack(*values)


def encode_odometry(msg: dict[str, Any]) -> bytes:
    """``nav_msgs/msg/Odometry``."""
    stamp = msg["header"]["stamp"]  # header, then a string: no padding to 8 between
    head = _STAMP.pack(int(stamp["sec"]), int(stamp["nanosec"]))
    frame, offset = _string(msg["header"]["frame_id"], len(head))
    child, offset = _string(msg["child_frame_id"], offset)
    pad = b"\0" * (-offset % 8)
    pose, twist = msg["pose"], msg["twist"]
    values = (
        *_xyz(pose["pose"]["position"]),
        *_xyzw(pose["pose"]["orientation"]),
        *map(float, pose["covariance"]),
        *_xyz(twist["twist"]["linear"]),
        *_xyz(twist["twist"]["angular"]),
        *map(float, twist["covariance"]),
    )
    return _HEADER + head + frame + child + pad + _ODOM.pack(*values)


def encode_wrench_stamped(msg: dict[str, Any]) -> bytes:
    """``geometry_msgs/msg/WrenchStamped``."""
    head, _ = _header(msg["header"])
    w = msg["wrench"]
    return _HEADER + head + _WRENCH.pack(*_xyz(w["force"]), *_xyz(w["torque"]))


def encode_float64(msg: dict[str, Any]) -> bytes:
    """``std_msgs/msg/Float64``."""
    return _HEADER + _DOUBLE.pack(float(msg["data"]))


def encode_string(msg: dict[str, Any]) -> bytes:
    """``std_msgs/msg/String``."""
    data, _ = _string(msg["data"], 0)
    return _HEADER + data


def encode_joint_state(msg: dict[str, Any]) -> bytes:
    """``sensor_msgs/msg/JointState``: a header, ``name`` (string[]) and ``position``,
    ``velocity``, ``effort`` (float64[]); each sequence a uint32 count (aligned to 4),
    each double aligned to 8 (so an empty sequence has no padding after its count)."""
    stamp = msg["header"]["stamp"]
    parts = [_STAMP.pack(int(stamp["sec"]), int(stamp["nanosec"]))]
    frame, offset = _string(msg["header"]["frame_id"], len(parts[0]))
    parts.append(frame)
    names = list(msg["name"])
    pad = -offset % 4
    parts.append(b"\0" * pad + _UINT32.pack(len(names)))
    offset += pad + 4
    for name in names:
        text, offset = _string(name, offset)
        parts.append(text)
    for key in ("position", "velocity", "effort"):
        values = [float(v) for v in msg[key]]
        pad = -offset % 4
        parts.append(b"\0" * pad + _UINT32.pack(len(values)))
        offset += pad + 4
        if values:
            pad = -offset % 8
            parts.append(b"\0" * pad + struct.pack(f"<{len(values)}d", *values))
            offset += pad + 8 * len(values)
    return _HEADER + b"".join(parts)


#: Encoder per full type name; other types use ``mcap_ros2``'s dynamic encoder.
ENCODERS: dict[str, Encoder] = {
    ros2_msgs.IMU: encode_imu,
    ros2_msgs.ODOMETRY: encode_odometry,
    ros2_msgs.WRENCH_STAMPED: encode_wrench_stamped,
    ros2_msgs.FLOAT64: encode_float64,
    ros2_msgs.STRING: encode_string,
    ros2_msgs.JOINT_STATE: encode_joint_state,
}


_NS_PER_S = 1_000_000_000


def _rows(buf: np.ndarray) -> list[bytes]:
    """The rows of a (m, size) uint8 buffer as m bytes objects."""
    raw, size = buf.tobytes(), buf.shape[1]
    return [raw[i : i + size] for i in range(0, len(raw), size)]


def encode_stamped_rows(
    stamps_ns: Sequence[int], strings: Sequence[str], values: ArrayLike
) -> list[bytes]:
    """Messages laid out as a header stamp, the ``strings`` (the header's ``frame_id``
    first; fixed for the topic), padding to 8 and a fixed number of doubles:
    ``geometry_msgs/WrenchStamped`` (strings: frame; values: force, torque) and
    ``nav_msgs/Odometry`` (frame, child frame; the 85 doubles of pose and twist), one per
    row of ``values`` (m, n), stamped ``stamps_ns`` (m ints, ns).  Byte for byte what
    :data:`ENCODERS` give for the same messages."""
    vals = np.asarray(values, dtype=np.float64)
    ns = np.asarray(stamps_ns, dtype=np.int64)
    m, n = vals.shape
    if ns.shape != (m,):
        raise ValueError(f"{ns.shape[0]} stamps for {m} rows")
    middle, offset = b"", _STAMP.size
    for text in strings:
        part, offset = _string(text, offset)
        middle += part
    middle += b"\0" * (-offset % 8)
    start = len(_HEADER) + _STAMP.size + len(middle)
    buf = np.empty((m, start + 8 * n), dtype=np.uint8)
    buf[:, : len(_HEADER)] = np.frombuffer(_HEADER, dtype=np.uint8)
    stamp = buf[:, len(_HEADER) : len(_HEADER) + _STAMP.size]
    stamp[:, :4] = (ns // _NS_PER_S).astype("<i4").view(np.uint8).reshape(m, 4)
    stamp[:, 4:] = (ns % _NS_PER_S).astype("<u4").view(np.uint8).reshape(m, 4)
    buf[:, len(_HEADER) + _STAMP.size : start] = np.frombuffer(middle, dtype=np.uint8)
    buf[:, start:] = vals.astype("<f8").view(np.uint8).reshape(m, 8 * n)
    return _rows(buf)


def encode_float64_rows(values: ArrayLike) -> list[bytes]:
    """``std_msgs/msg/Float64`` messages, one per value: :func:`encode_float64`'s bytes."""
    vals = np.asarray(values, dtype=np.float64).reshape(-1)
    buf = np.empty((vals.size, len(_HEADER) + 8), dtype=np.uint8)
    buf[:, : len(_HEADER)] = np.frombuffer(_HEADER, dtype=np.uint8)
    buf[:, len(_HEADER) :] = vals.astype("<f8").view(np.uint8).reshape(-1, 8)
    return _rows(buf)
