"""The incremental parser of the HWT905 binary stream: chunks in, assembled samples out.

:class:`WitFrameParser` accepts arbitrary chunks, verifies frames by checksum,
resynchronises after corrupt, truncated or foreign bytes (counting them,
:class:`ParserStats`) and assembles one sample per output cycle (see its docstring).
The frame layout and scales are :mod:`detector.io.witmotion.protocol`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field, fields
from types import SimpleNamespace

import numpy as np

from detector.io.witmotion.protocol import (
    DEFAULT_SCALES,
    FRAME_HEADER,
    FRAME_LEN,
    KNOWN_TYPES,
    TYPE_ACCEL,
    TYPE_ANGLE,
    TYPE_GYRO,
    WitScales,
    checksum,
)
from detector.trace import FloatArray


@dataclass(frozen=True, kw_only=True)
class WitSample:
    """One assembled output cycle, SI units, sensor frame.

    Attributes:
        accel: specific force, m/s^2, (3,).
        gyro: angular rate, rad/s, (3,).
        angles: fused roll, pitch, yaw, rad, (3,), or None when no angle frame came.
        temperature_c: sensor temperature from the accel frame, degC.
    """

    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray | None
    temperature_c: float


@dataclass(frozen=True, kw_only=True)
class ParserStats:
    """Counters of a :class:`WitFrameParser` (a snapshot).

    Attributes:
        frames: frames with a valid checksum.
        samples: samples emitted.
        bad_checksum: corrupt frames (checksum mismatch) skipped.
        truncated: frames cut short (a valid frame starts inside them, or the stream
            ends inside them).
        garbage_bytes: bytes skipped while searching for a frame header.
        other_frames: valid frames of types not used here (time, mag, GPS, ...).
        dropped_frames: valid accel/gyro/angle frames that did not complete a sample
            (out of order, repeated, or the cycle's accel frame missing).
    """

    frames: int = 0
    samples: int = 0
    bad_checksum: int = 0
    truncated: int = 0
    garbage_bytes: int = 0
    other_frames: int = 0
    dropped_frames: int = 0

    @property
    def problems(self) -> int:
        """Number of corrupt, truncated and dropped frames (0 for a clean stream)."""
        return self.bad_checksum + self.truncated + self.dropped_frames


def _zero_counters() -> SimpleNamespace:
    """The parser's running counters: one per :class:`ParserStats` field, all 0."""
    return SimpleNamespace(**{f.name: 0 for f in fields(ParserStats)})


@dataclass
class _Partial:
    frames: dict[int, tuple[int, int, int, int]] = field(default_factory=dict)


class WitFrameParser:
    """Incremental parser of the HWT905 binary stream.

    ``feed(chunk)`` accepts any byte chunks (frames may be split anywhere) and returns
    the samples completed so far; ``flush()`` ends the stream.  Frames are verified by
    checksum; after a corrupt frame, garbage or a truncated frame the parser
    resynchronises on the next valid frame, counting what it skipped (:attr:`stats`).
    A decision is only taken once enough bytes have arrived, so any chunking of the same
    stream gives the same samples and counts.

    Sample assembly: an accel frame (0x51) starts a cycle; a gyro frame (0x52) must
    follow; an angle frame (0x53) completes the sample at once.  Without angle frames the
    sample is emitted when the next cycle's accel frame arrives (or at ``flush``), with
    ``angles=None``.  Other frames (time, magnetometer, ...) are counted and skipped.
    """

    def __init__(self, scales: WitScales = DEFAULT_SCALES) -> None:
        self._scales = scales
        self._buf = bytearray()
        self._n = _zero_counters()
        self._partial = _Partial()

    @property
    def stats(self) -> ParserStats:
        """A snapshot of the counters."""
        return ParserStats(**vars(self._n))

    def feed(self, chunk: bytes) -> list[WitSample]:
        """Parse ``chunk``; return the samples it completed (possibly none)."""
        self._buf += chunk
        return self._scan(final=False)

    def flush(self) -> list[WitSample]:
        """End of stream: settle the buffered bytes, emit a last complete sample."""
        out = self._scan(final=True)
        if self._buf:
            self._n.truncated += 1
            self._buf.clear()
        out += self._end_cycle()
        return out

    def _valid_at(self, k: int) -> bool:
        buf = self._buf
        return (
            k + FRAME_LEN <= len(buf)
            and buf[k] == FRAME_HEADER
            and buf[k + 1] in KNOWN_TYPES
            and checksum(buf[k : k + 10]) == buf[k + 10]
        )

    def _scan(self, *, final: bool) -> list[WitSample]:
        buf = self._buf
        out: list[WitSample] = []
        i = 0
        while True:
            j = buf.find(FRAME_HEADER, i)
            if j < 0:
                self._n.garbage_bytes += len(buf) - i
                i = len(buf)
                break
            self._n.garbage_bytes += j - i
            i = j
            if len(buf) - i < 2:
                break
            if buf[i + 1] not in KNOWN_TYPES:
                self._n.garbage_bytes += 1
                i += 1
                continue
            if len(buf) - i < FRAME_LEN:
                break
            if checksum(buf[i : i + 10]) == buf[i + 10]:
                out += self._frame(buf[i + 1], struct.unpack_from("<4h", buf, i + 2))
                i += FRAME_LEN
                continue
            # Checksum mismatch: truncated if a valid frame starts inside, else corrupt.
            start, undecided = None, False
            for k in range(i + 1, i + FRAME_LEN):
                if buf[k] != FRAME_HEADER:
                    continue
                if k + FRAME_LEN > len(buf) and not final:
                    undecided = True  # this candidate needs bytes not yet received
                    break
                if self._valid_at(k):
                    start = k
                    break
            if undecided:
                break
            if start is not None:
                self._n.truncated += 1
                i = start
            else:
                self._n.bad_checksum += 1
                i += FRAME_LEN
        if final and len(buf) - i > 0 and buf.find(FRAME_HEADER, i) < 0:
            self._n.garbage_bytes += len(buf) - i
            i = len(buf)
        del buf[:i]
        return out

    def _frame(self, frame_type: int, values: tuple[int, ...]) -> list[WitSample]:
        self._n.frames += 1
        partial = self._partial.frames
        v = (values[0], values[1], values[2], values[3])
        if frame_type == TYPE_ACCEL:
            out = self._end_cycle()  # an accel frame starts a new cycle
            self._partial.frames[TYPE_ACCEL] = v
            return out
        if frame_type == TYPE_GYRO:
            if TYPE_ACCEL in partial and TYPE_GYRO not in partial:
                partial[TYPE_GYRO] = v
            else:
                self._n.dropped_frames += 1
            return []
        if frame_type == TYPE_ANGLE:
            if TYPE_GYRO in partial:
                partial[TYPE_ANGLE] = v
                return self._end_cycle()
            self._n.dropped_frames += 1
            return []
        self._n.other_frames += 1
        return []

    def _end_cycle(self) -> list[WitSample]:
        partial = self._partial.frames
        if not partial:
            return []
        self._partial = _Partial()
        if TYPE_GYRO not in partial:
            self._n.dropped_frames += len(partial)
            return []
        s = self._scales
        acc, gyr = partial[TYPE_ACCEL], partial[TYPE_GYRO]
        ang = partial.get(TYPE_ANGLE)
        self._n.samples += 1
        return [
            WitSample(
                accel=np.array(acc[:3], dtype=float) * s.accel_lsb,
                gyro=np.array(gyr[:3], dtype=float) * s.gyro_lsb,
                angles=None if ang is None else np.array(ang[:3], dtype=float) * s.angle_lsb,
                temperature_c=acc[3] * s.temperature_per_count,
            )
        ]


def stats_warning(stats: ParserStats) -> str | None:
    """A warning summarising skipped bytes and frames, or None for a clean stream."""
    if not (stats.problems or stats.garbage_bytes):
        return None
    return (
        f"binary stream: skipped {stats.bad_checksum} corrupt and {stats.truncated} "
        f"truncated frames, {stats.dropped_frames} unmatched frames and "
        f"{stats.garbage_bytes} garbage bytes; timestamps assume no lost samples"
    )
