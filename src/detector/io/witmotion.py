"""WitMotion HWT905 recordings: the PC recorder's text files and the binary serial stream.

Text files (WitMotion's PC software "record" output): a header row such as
``Chiptime  ax(g)  ay(g)  az(g)  wx(deg/s)  wy(deg/s)  wz(deg/s)  AngleX(deg) ...`` or
``Time(s)  ax(g) ...`` (possibly after a few lines of device information), then one row
per sample, separated by tabs, commas or spaces, decimal point or comma.  Time comes
from a numeric ``Time(s)`` column if present, else from a clock column (``Chiptime``,
``ChipTime``, ``Chip Time()`` or a bare ``Time``) holding ``2024-5-10 12:30:01.250`` (read
as UTC) or ``12:30:01.250`` (seconds since midnight; a midnight wrap is unwrapped).

Binary stream (WitMotion standard protocol): 11-byte frames ``0x55, type, 4 x int16 LE,
checksum`` (checksum = low byte of the sum of the first 10 bytes); types 0x51 accel,
0x52 gyro, 0x53 angle, 0x54 magnetometer (0x50 time and other known types are counted
and skipped); scales 16 g, 2000 deg/s and 180 deg per 32768.  :class:`WitFrameParser`
accepts arbitrary chunks and assembles one sample per output cycle (see its docstring).
The stream carries no time: :func:`read_witmotion_bin` stamps sample k at k / rate_hz.
"""

from __future__ import annotations

import calendar
import math
import os
import re
import struct
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from detector.io.checks import (
    DEFAULT_LIMITS,
    MAX_QUOTED_CHARS,
    STANDARD_GRAVITY,
    CheckLimits,
    Mount,
    RawSamples,
    ReadError,
    finalize,
    printable,
)
from detector.io.csv_reader import (
    build_columns,
    detect_delimiter,
    parse_column,
    raw_from_table,
    read_lines,
    split_line,
    to_float,
)
from detector.sensor import HWT905_ACCEL_RANGE_G, HWT905_GYRO_RANGE_DPS, IMU_RATE_HZ
from detector.trace import FloatArray, ImuTrace

# --- binary protocol -------------------------------------------------------------------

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


@dataclass
class _Counters:
    frames: int = 0
    samples: int = 0
    bad_checksum: int = 0
    truncated: int = 0
    garbage_bytes: int = 0
    other_frames: int = 0
    dropped_frames: int = 0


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
        self._n = _Counters()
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


def samples_to_raw(samples: list[WitSample], rate_hz: float, warnings: list[str]) -> RawSamples:
    """Stack samples stamped k / rate_hz (s); angles dropped (warning) if any is missing."""
    n = len(samples)
    accel = np.array([s.accel for s in samples]).reshape(n, 3)
    gyro = np.array([s.gyro for s in samples]).reshape(n, 3)
    with_angles = [s.angles is not None for s in samples]
    angles = None
    if all(with_angles):
        angles = np.array([s.angles for s in samples]).reshape(n, 3)
    elif any(with_angles):
        warnings.append(f"{n - sum(with_angles)} samples lack an angle frame; angles dropped")
    return RawSamples(t=np.arange(n) / rate_hz, accel=accel, gyro=gyro, angles=angles)


def stats_warning(stats: ParserStats) -> str | None:
    """A warning summarising skipped bytes and frames, or None for a clean stream."""
    if not (stats.problems or stats.garbage_bytes):
        return None
    return (
        f"binary stream: skipped {stats.bad_checksum} corrupt and {stats.truncated} "
        f"truncated frames, {stats.dropped_frames} unmatched frames and "
        f"{stats.garbage_bytes} garbage bytes; timestamps assume no lost samples"
    )


def read_witmotion_bin(
    path: str | os.PathLike[str],
    *,
    rate_hz: float = IMU_RATE_HZ,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    mount: Mount | None = None,
    scales: WitScales = DEFAULT_SCALES,
    limits: CheckLimits = DEFAULT_LIMITS,
) -> ImuTrace:
    """Read a captured HWT905 binary stream; sample k is stamped k / ``rate_hz`` s.

    Returns an :class:`ImuTrace` (SI, ``t0_stamp_s`` = 0); parser counts are in
    ``meta["parser"]``.  Raises :class:`ReadError` when no sample can be assembled.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot open {p}: {exc.strerror}") from exc
    if not data:
        raise ReadError(f"{p.name}: empty file")
    if not rate_hz > 0:
        raise ReadError(f"sample rate must be positive, got {rate_hz} Hz")
    parser = WitFrameParser(scales)
    samples = parser.feed(data) + parser.flush()
    stats = parser.stats
    if not samples:
        raise ReadError(
            f"{p.name}: no WitMotion samples found ({stats.frames} valid frames, "
            f"{stats.garbage_bytes} garbage bytes): not an HWT905 binary capture?"
        )
    warnings: list[str] = []
    if (warning := stats_warning(stats)) is not None:
        warnings.append(warning)
    raw = samples_to_raw(samples, rate_hz, warnings)
    return finalize(
        raw,
        source=p.name,
        t0_stamp_s=0.0,
        dt=1.0 / rate_hz,
        mount=mount,
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        limits=limits,
        warnings=warnings,
        meta={"format": "witmotion-bin", "parser": vars(stats), "rate_hz": rate_hz},
    )


# --- text files --------------------------------------------------------------------------

_CLOCK_NAMES = {"chiptime", "time"}
_DATE_TOKEN = re.compile(r"^\d{4}[-/]\d{1,2}[-/]\d{1,2}$")
_CLOCK_FORMATS = (
    "%Y-%m-%d %H:%M:%S.%f",
    "%Y-%m-%d %H:%M:%S",
    "%Y/%m/%d %H:%M:%S.%f",
    "%Y/%m/%d %H:%M:%S",
)
_US_PER_S = 1_000_000
_US_PER_DAY = 86400 * _US_PER_S


def clock_microseconds(text: str) -> int:
    """Microseconds from ``2024-5-10 12:30:01.250`` (UTC epoch) or ``12:30:01.250`` (of day).

    Integers, so that differences of epoch times keep microsecond precision.
    """
    s = text.strip()
    for fmt in _CLOCK_FORMATS:
        try:
            stamp = datetime.strptime(s, fmt)
        except ValueError:
            continue
        return calendar.timegm(stamp.timetuple()) * _US_PER_S + stamp.microsecond
    match = re.fullmatch(r"(\d{1,2}):(\d{1,2}):(\d{1,2})(?:\.(\d{1,6}))?", s)
    if match is None:
        raise ValueError(f"not a clock time: {text!r}")
    h, m, sec, frac = match.groups()
    whole = (int(h) * 3600 + int(m) * 60 + int(sec)) * _US_PER_S
    return whole + int((frac or "0").ljust(6, "0"))


def _clock_key(cell: str) -> str:
    return re.sub(r"[\s_()\-]", "", cell.lower())


def _is_header(cells: list[str]) -> bool:
    return any((c := parse_column(cell)) is not None and c.quantity == "accel" for cell in cells)


def _merge_datetime(cells: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(cells):
        if _DATE_TOKEN.match(cells[k]) and k + 1 < len(cells) and ":" in cells[k + 1]:
            out.append(f"{cells[k]} {cells[k + 1]}")
            k += 2
        else:
            out.append(cells[k])
            k += 1
    return out


def _find_header(lines: list[str], name: str) -> tuple[int, str | None, list[str]]:
    """Index, delimiter and cells of the WitMotion header line."""
    header_at = next(
        (k for k, line in enumerate(lines) if _is_header(split_line(line, detect_delimiter(line)))),
        None,
    )
    if header_at is None:
        raise ReadError(
            f"{name}: no WitMotion header (expected columns like 'ax(g)' and 'wx(deg/s)')"
        )
    delimiter = detect_delimiter(lines[header_at])
    return header_at, delimiter, split_line(lines[header_at], delimiter)


def _data_rows(
    lines: list[str], header_at: int, delimiter: str | None, n_fields: int, name: str
) -> list[tuple[int, list[str]]]:
    """(line number, cells) of every data row after the header."""
    rows = []
    for line_no, line in enumerate(lines[header_at + 1 :], start=header_at + 2):
        if not line.strip():
            continue
        cells = split_line(line, delimiter)
        if delimiter is None:
            cells = _merge_datetime(cells)
        while len(cells) > n_fields and cells[-1] == "":
            cells.pop()
        if len(cells) != n_fields:
            raise ReadError(
                f"{name}: line {line_no} has {len(cells)} fields, the header has {n_fields}"
            )
        rows.append((line_no, cells))
    if not rows:
        raise ReadError(f"{name}: header but no data rows")
    return rows


def _time_columns(header: list[str], first: list[str], name: str) -> tuple[int | None, int | None]:
    """(numeric time column, clock column): exactly one of them is not None."""
    numeric_time = next(
        (
            k
            for k, cell in enumerate(header)
            if (c := parse_column(cell)) is not None and c.quantity == "time" and c.unit
        ),
        None,
    )
    if numeric_time is not None:
        return numeric_time, None
    # the sensor's chip clock first, then the PC's receive time
    clock = next(
        (
            k
            for key in ("chiptime", "time")
            for k, cell in enumerate(header)
            if _clock_key(cell) == key and ":" in first[k]
        ),
        None,
    )
    if clock is None:
        raise ReadError(
            f"{name}: no time column ('Time(s)' or a 'Chiptime' clock); "
            f"header: {printable(', '.join(header), MAX_QUOTED_CHARS)}"
        )
    return None, clock


def _parse_cells(
    rows: list[tuple[int, list[str]]],
    header: list[str],
    *,
    clock: int | None,
    used: set[int],
    decimal_comma: bool,
    name: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The numeric table (NaN where unused) and the clock column in microseconds."""
    data = np.full((len(rows), len(header)), np.nan)
    t_us = np.zeros(len(rows), dtype=np.int64)
    for r, (line_no, cells) in enumerate(rows):
        for c, cell in enumerate(cells):
            if c == clock:
                try:
                    t_us[r] = clock_microseconds(cell)
                except ValueError:
                    raise ReadError(
                        f"{name}: line {line_no}: bad time {cell!r} in column {header[c]!r}"
                    ) from None
                continue
            if c not in used:
                continue
            try:
                data[r, c] = to_float(cell, decimal_comma=decimal_comma)
            except ValueError:
                raise ReadError(
                    f"{name}: line {line_no}, column {header[c]!r}: not a number: {cell!r}"
                ) from None
    return data, t_us


def _clock_times(t_us: np.ndarray) -> tuple[np.ndarray, float]:
    """(t in s from the first sample, first time in s) of a clock column in us.

    A clock-only time wraps at midnight: unwrapped (a jump back by more than 12 h).
    """
    wraps = np.concatenate([[0], np.cumsum(np.diff(t_us) < -_US_PER_DAY // 2)])
    t_us = t_us + wraps * _US_PER_DAY
    return (t_us - t_us[0]) / _US_PER_S, int(t_us[0]) / _US_PER_S


def read_witmotion_txt(
    path: str | os.PathLike[str],
    *,
    motor_on_s: float | None = None,
    motor_off_s: float | None = None,
    dt: float | None = None,
    mount: Mount | None = None,
    limits: CheckLimits = DEFAULT_LIMITS,
) -> ImuTrace:
    """Read a WitMotion PC-recorder text file (see the module docstring).

    Returns an :class:`ImuTrace` (SI, t in s from the first sample; ``t0_stamp_s`` the
    first time: UTC epoch for dated chip times, seconds of day for clock-only times).
    Raises :class:`ReadError` with a one-line message.
    """
    p = Path(path)
    lines = read_lines(p)
    header_at, delimiter, header = _find_header(lines, p.name)
    rows = _data_rows(lines, header_at, delimiter, len(header), p.name)
    numeric_time, clock = _time_columns(header, rows[0][1], p.name)
    masked = [
        "" if (k == clock or (_clock_key(c) in _CLOCK_NAMES and k != numeric_time)) else c
        for k, c in enumerate(header)
    ]
    columns = build_columns(masked, {}, p.name)
    data, t_us = _parse_cells(
        rows,
        header,
        clock=clock,
        used=set(columns.index.values()),
        decimal_comma=delimiter != ",",
        name=p.name,
    )
    if clock is None:
        t = columns.column(data, "time")
        t0_stamp_s = float(t[0])
    else:
        t, t0_stamp_s = _clock_times(t_us)
    warnings: list[str] = []
    raw = raw_from_table(data, t, columns, p.name, warnings)
    return finalize(
        raw,
        source=p.name,
        t0_stamp_s=t0_stamp_s,
        dt=dt,
        mount=mount,
        motor_on_s=motor_on_s,
        motor_off_s=motor_off_s,
        limits=limits,
        warnings=warnings,
        meta={"format": "witmotion-txt", "header": header},
    )
