"""Reading WitMotion's PC-recorder text files (the "record" output) into a trace.

A header row such as
``Chiptime  ax(g)  ay(g)  az(g)  wx(deg/s)  wy(deg/s)  wz(deg/s)  AngleX(deg) ...`` or
``Time(s)  ax(g) ...`` (possibly after a few lines of device information), then one row
per sample, separated by tabs, commas or spaces, decimal point or comma.  Time comes
from a numeric ``Time(s)`` column if present, else from a clock column (``Chiptime``,
``ChipTime``, ``Chip Time()`` or a bare ``Time``) holding ``2024-5-10 12:30:01.250`` (read
as UTC) or ``12:30:01.250`` (seconds since midnight; a midnight wrap is unwrapped).
"""

from __future__ import annotations

import calendar
import os
import re
from datetime import datetime
from pathlib import Path

import numpy as np

from detector.io.checks import (
    DEFAULT_LIMITS,
    MAX_QUOTED_CHARS,
    CheckLimits,
    Mount,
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
from detector.trace import ImuTrace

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
