"""Readers and writers of IMU recordings (MCAP, CSV, WitMotion text and binary, serial).

Every reader returns a :class:`detector.trace.ImuTrace` (SI units, robot axes after the
optional mounting, t in s from the first sample) and raises :class:`ReadError` (a
``ValueError`` with a one-line message) on bad input.  Warnings (resampling, clipping,
inferred motor) are in ``trace.meta["warnings"]``.
"""

from __future__ import annotations

from detector.io.checks import CheckLimits, Mount, ReadError, parse_mount

__all__ = ["CheckLimits", "Mount", "ReadError", "parse_mount"]
