"""Readers and writers of IMU recordings (MCAP, rosbag2, CSV, WitMotion text and binary, serial).

Every reader returns a :class:`detector.trace.ImuTrace` (SI units, robot axes after the
optional mounting, t in s from the first sample) and raises :class:`ReadError` (a
``ValueError`` with a one-line message) on bad input.  Warnings (resampling, clipping,
inferred motor) are in ``trace.meta["warnings"]``.  :func:`read_trace` picks the reader
from the format name or, for ``"auto"``, from the file's content and extension.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from detector.io.checks import DEFAULT_LIMITS, CheckLimits, Mount, ReadError, parse_mount
from detector.sensor import IMU_RATE_HZ
from detector.trace import ImuTrace

__all__ = [
    "FORMATS",
    "CheckLimits",
    "Mount",
    "ReadError",
    "ReadOptions",
    "detect_format",
    "parse_mount",
    "read_trace",
]

#: Format names accepted by :func:`read_trace` (CLI ``--format``).
FORMATS = ("auto", "mcap", "rosbag2", "csv", "witmotion-txt", "witmotion-bin")

_SNIFF_BYTES = 4096
_WITMOTION_MARKERS = ("chiptime", "chip time", "anglex(deg)", "angle x(deg)")


@dataclass(frozen=True, kw_only=True)
class ReadOptions:
    """Options shared by the readers (each ignores what its format cannot use)."""

    topic: str | None = None  # MCAP, rosbag2: the Imu topic (default: the only one, or /imu)
    motor_topic: str | None = None  # MCAP, rosbag2: the drive command (detector.io.ros_topics)
    wheel_topic: str | None = None  # MCAP, rosbag2: the wheels' JointState topic
    motor_threshold: float | None = None  # MCAP, rosbag2: "moving" level of the command
    frame_id: str | None = None  # MCAP, rosbag2: the IMU publisher by header frame_id (several)
    channel: int | None = None  # MCAP, rosbag2: the IMU publisher by channel id (several)
    units: str | None = None  # CSV: units for columns without one ("accel=g,gyro=deg/s")
    mount: Mount | None = None  # sensor mounting (None: sensor axes are robot axes)
    motor_on_s: float | None = None  # s from the first sample; overrides a recorded u_m
    motor_off_s: float | None = None  # s from the first sample
    rate_hz: float | None = None  # Hz; binary: stamping rate (default 20); others: resample
    limits: CheckLimits = DEFAULT_LIMITS  # input check limits


def detect_format(path: str | os.PathLike[str]) -> str:
    """Guess the format of a file from its first bytes, then its extension.

    A directory with ``metadata.yaml``, a ``.db3`` file or SQLite magic -> ``rosbag2``;
    MCAP magic -> ``mcap``; a valid WitMotion frame at the start -> ``witmotion-bin``;
    text with WitMotion column names (``Chiptime``, ``AngleX(deg)``) ->
    ``witmotion-txt``; other text -> ``csv``.  Raises :class:`ReadError` for an empty or
    unreadable file.
    """
    from detector.io.mcap_reader import MCAP_MAGIC
    from detector.io.rosbag_reader import ROSBAG2_METADATA, SQLITE_MAGIC
    from detector.io.witmotion.protocol import FRAME_LEN, KNOWN_TYPES, checksum

    p = Path(path)
    if p.is_dir():
        if (p / ROSBAG2_METADATA).is_file():
            return "rosbag2"
        raise ReadError(f"{p}: a directory without {ROSBAG2_METADATA} (not a rosbag2 bag)")
    try:
        with open(p, "rb") as f:
            head = f.read(_SNIFF_BYTES)
    except OSError as exc:
        raise ReadError(f"cannot open {p}: {exc.strerror}") from exc
    if not head:
        raise ReadError(f"{p.name}: empty file")
    if head.startswith(SQLITE_MAGIC) or p.suffix.lower() == ".db3":
        return "rosbag2"
    if head.startswith(MCAP_MAGIC) or p.suffix.lower() == ".mcap":
        return "mcap"
    for k in range(min(len(head) - FRAME_LEN, 2 * FRAME_LEN) + 1):
        frame = head[k : k + FRAME_LEN]
        if frame[0] == 0x55 and frame[1] in KNOWN_TYPES and checksum(frame) == frame[10]:
            return "witmotion-bin"
    text = head.decode("latin-1").lower()
    if any(marker in text for marker in _WITMOTION_MARKERS):
        return "witmotion-txt"
    if p.suffix.lower() in (".bin", ".raw", ".dat"):
        return "witmotion-bin"
    return "csv"


def read_trace(
    path: str | os.PathLike[str], fmt: str = "auto", options: ReadOptions | None = None
) -> ImuTrace:
    """Read ``path`` as ``fmt`` (one of :data:`FORMATS`) with ``options``."""
    from detector.io.csv_reader import read_csv
    from detector.io.mcap_reader import read_mcap
    from detector.io.rosbag_reader import read_rosbag2
    from detector.io.witmotion.binary import read_witmotion_bin
    from detector.io.witmotion.text import read_witmotion_txt

    o = options or ReadOptions()
    if fmt not in FORMATS:
        raise ReadError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    if fmt == "auto":
        fmt = detect_format(path)
    dt = None if o.rate_hz is None else 1.0 / o.rate_hz
    common = {
        "motor_on_s": o.motor_on_s,
        "motor_off_s": o.motor_off_s,
        "mount": o.mount,
        "limits": o.limits,
    }
    ros = {
        "topic": o.topic,
        "motor_topic": o.motor_topic,
        "wheel_topic": o.wheel_topic,
        "motor_threshold": o.motor_threshold,
    }
    publisher = {"frame_id": o.frame_id, "channel_id": o.channel}
    if fmt == "mcap":
        return read_mcap(path, dt=dt, **ros, **publisher, **common)
    if fmt == "rosbag2":
        return read_rosbag2(path, dt=dt, **ros, **publisher, **common)
    if fmt == "csv":
        return read_csv(path, units=o.units, dt=dt, **common)
    if fmt == "witmotion-txt":
        return read_witmotion_txt(path, dt=dt, **common)
    return read_witmotion_bin(path, rate_hz=o.rate_hz or IMU_RATE_HZ, **common)
