"""WitMotion HWT905 standard protocol: frame layout, register scales and the encoder.

11-byte frames ``0x55, type, 4 x int16 LE, checksum`` (checksum = low byte of the sum of
the first 10 bytes); types 0x51 accel, 0x52 gyro, 0x53 angle, 0x54 magnetometer, 0x50
time (0x50 ... 0x5A known); scales 16 g, 2000 deg/s and 180 deg per 32768.  The parser of
a stream is :mod:`detector.io.witmotion.parser`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from detector.io.checks import STANDARD_GRAVITY
from detector.sensor import HWT905_ACCEL_RANGE_G, HWT905_GYRO_RANGE_DPS
from detector.trace import FloatArray

FRAME_HEADER = 0x55  # WitMotion standard protocol: first byte of every frame
FRAME_LEN = 11  # bytes per frame
TYPE_TIME = 0x50
TYPE_ACCEL = 0x51
TYPE_GYRO = 0x52
TYPE_ANGLE = 0x53
TYPE_MAG = 0x54
#: Frame types of the standard protocol (0x50 time ... 0x5A GPS accuracy).
KNOWN_TYPES = frozenset(range(0x50, 0x5B))
_INT16_FULL = 32768.0  # counts per full scale


@dataclass(frozen=True, kw_only=True)
class WitScales:
    """Full scales of the HWT905 registers (count / 32768 x full scale)."""

    accel_g: float = HWT905_ACCEL_RANGE_G  # g; HWT905 accelerometer range (datasheet)
    gyro_dps: float = HWT905_GYRO_RANGE_DPS  # deg/s; HWT905 gyro range (datasheet)
    angle_deg: float = 180.0  # deg; angle register scale (WitMotion protocol)
    temperature_per_count: float = 0.01  # degC per count (WitMotion protocol)

    @property
    def accel_lsb(self) -> float:
        """Accelerometer resolution, m/s^2 per count."""
        return self.accel_g * STANDARD_GRAVITY / _INT16_FULL

    @property
    def gyro_lsb(self) -> float:
        """Gyro resolution, rad/s per count."""
        return math.radians(self.gyro_dps) / _INT16_FULL

    @property
    def angle_lsb(self) -> float:
        """Angle resolution, rad per count."""
        return math.radians(self.angle_deg) / _INT16_FULL


DEFAULT_SCALES = WitScales()


def checksum(frame_head: bytes) -> int:
    """Low byte of the sum of the first 10 bytes of a frame (WitMotion protocol)."""
    return sum(frame_head[:10]) & 0xFF


def encode_frame(frame_type: int, values: tuple[int, int, int, int]) -> bytes:
    """One 11-byte frame of four int16 values (little-endian) with its checksum."""
    head = struct.pack("<BB4h", FRAME_HEADER, frame_type, *values)
    return head + bytes([checksum(head)])


def _counts(values: FloatArray, lsb: float) -> tuple[int, int, int]:
    c = np.clip(np.round(np.asarray(values, dtype=float) / lsb), -32768, 32767).astype(int)
    return int(c[0]), int(c[1]), int(c[2])


def encode_sample(
    accel: FloatArray,
    gyro: FloatArray,
    angles: FloatArray | None = None,
    *,
    temperature_c: float = 25.0,
    scales: WitScales = DEFAULT_SCALES,
) -> bytes:
    """Frames of one output cycle (accel m/s^2, gyro rad/s, angles rad; sensor frame).

    Values are rounded to the register resolution and saturate at full scale, as the
    sensor does.  Emits 0x51, 0x52 and (when ``angles`` is given) 0x53, in that order.
    Used by tests and by replay tools (e.g. to feed a pseudo-terminal).
    """
    temp = round(temperature_c / scales.temperature_per_count)
    out = encode_frame(TYPE_ACCEL, (*_counts(accel, scales.accel_lsb), temp))
    out += encode_frame(TYPE_GYRO, (*_counts(gyro, scales.gyro_lsb), temp))
    if angles is not None:
        out += encode_frame(TYPE_ANGLE, (*_counts(angles, scales.angle_lsb), 0))
    return out


def quantise(values: FloatArray, lsb: float) -> FloatArray:
    """Round to the register resolution ``lsb`` and saturate like the int16 registers."""
    return np.clip(np.round(np.asarray(values) / lsb), -32768, 32767) * lsb
