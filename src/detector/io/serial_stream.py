"""Live HWT905 samples from a serial port (or any byte source), for online detection.

The binary stream carries no time.  Each sample is stamped when it is assembled:

- ``stamp="rate"`` (default): sample k at k / rate_hz s.  The EKF's fixed interval
  holds exactly; a lost sample shifts later times by one interval (the parser counts
  corrupt and truncated frames, so such losses are visible in its stats).
- ``stamp="arrival"``: the host's monotonic clock at arrival, s from the first sample.
  USB-serial adapters deliver bytes in bursts (latency timers of a few ms to 16 ms), so
  these times jitter; use it to check the rate, not to feed a fixed-step filter.

pyserial is an optional dependency (``pip install paddysim[serial]``); it is imported
only when a port is opened.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from detector.io.checks import Mount, RawSamples, ReadError, apply_mount
from detector.io.witmotion.parser import ParserStats, WitFrameParser
from detector.io.witmotion.protocol import DEFAULT_SCALES, WitScales
from detector.sensor import IMU_RATE_HZ
from detector.trace import FloatArray

#: Bytes asked for per read; a read returns earlier with what arrived (port timeout).
READ_SIZE = 256


@dataclass(frozen=True, kw_only=True)
class StreamSample:
    """One live sample in robot axes (after the mounting), SI.

    Attributes:
        t: time, s from the first sample (see the module docstring for the stamping).
        accel: specific force, m/s^2, (3,).
        gyro: angular rate, rad/s, (3,).
        angles: roll, pitch, yaw, rad, (3,), or None.
        arrival_s: host monotonic clock at assembly, s from the first sample.
    """

    t: float
    accel: FloatArray
    gyro: FloatArray
    angles: FloatArray | None
    arrival_s: float


def open_serial(port: str, baud: int, *, timeout_s: float = 0.1) -> Any:
    """Open ``port`` at ``baud`` with pyserial (8N1, raw); ReadError when impossible."""
    try:
        import serial
    except ImportError:
        raise ReadError(
            "live serial input needs pyserial: pip install 'paddysim[serial]'"
        ) from None
    try:
        return serial.Serial(port, baudrate=baud, timeout=timeout_s)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise ReadError(f"cannot open serial port {port} at {baud} baud: {exc}") from None


class SampleStream:
    """Iterate :class:`StreamSample` from a byte source until it ends.

    Args:
        read: returns the next bytes (``b""`` on a timeout with no data); raising
            ``OSError`` (or pyserial's ``SerialException``, an ``OSError``) or returning
            None ends the stream, as does ``stop()``.
        rate_hz: nominal output rate, Hz (HWT905 configured rate; the paper's 20 Hz).
        stamp: ``"rate"`` or ``"arrival"`` (module docstring).
        mount: sensor mounting applied to every sample.
        scales: register full scales.
        clock: monotonic clock, s (injectable for tests).
    """

    def __init__(
        self,
        read: Callable[[], bytes | None],
        *,
        rate_hz: float = IMU_RATE_HZ,
        stamp: str = "rate",
        mount: Mount | None = None,
        scales: WitScales = DEFAULT_SCALES,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if stamp not in ("rate", "arrival"):
            raise ReadError(f"stamp must be 'rate' or 'arrival', got {stamp!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ReadError(f"sample rate must be positive, got {rate_hz} Hz")
        self._read = read
        self._dt = 1.0 / rate_hz
        self._stamp = stamp
        self._mount = mount or Mount()
        self._clock = clock
        self._parser = WitFrameParser(scales)
        self._count = 0
        self._t_first: float | None = None
        self._wall_first: float | None = None
        self._stopped = False

    @property
    def stats(self) -> ParserStats:
        """The frame parser's counters so far."""
        return self._parser.stats

    @property
    def t0_wall_s(self) -> float | None:
        """Wall-clock (UNIX epoch) time of the first sample, s; None before it."""
        return self._wall_first

    def stop(self) -> None:
        """End the iteration after the current read."""
        self._stopped = True

    def _convert(self, sample: Any) -> StreamSample:
        now = self._clock()
        if self._t_first is None:
            self._t_first = now
            self._wall_first = time.time()
        arrival = now - self._t_first
        t = self._count * self._dt if self._stamp == "rate" else arrival
        self._count += 1
        angles = None if sample.angles is None else sample.angles[None, :]
        raw = apply_mount(
            self._mount,
            RawSamples(
                t=np.zeros(1), accel=sample.accel[None, :], gyro=sample.gyro[None, :], angles=angles
            ),
        )
        return StreamSample(
            t=t,
            accel=raw.accel[0],
            gyro=raw.gyro[0],
            angles=None if raw.angles is None else raw.angles[0],
            arrival_s=arrival,
        )

    def __iter__(self) -> Iterator[StreamSample]:
        while not self._stopped:
            try:
                chunk = self._read()
            except OSError:
                break  # port closed or device gone: end of stream
            if chunk is None:
                break
            for sample in self._parser.feed(chunk):
                yield self._convert(sample)
        for sample in self._parser.flush():
            yield self._convert(sample)


def serial_reader(port_handle: Any) -> Callable[[], bytes | None]:
    """A ``read()`` for :class:`SampleStream` from an open pyserial port.

    Returns whatever arrived within the port's timeout (up to :data:`READ_SIZE` bytes).
    A closed pseudo-terminal or unplugged adapter raises ``SerialException``/``OSError``
    (both ``OSError``), which ends the stream.
    """

    def read() -> bytes | None:
        waiting = port_handle.in_waiting
        return port_handle.read(max(1, min(waiting, READ_SIZE)) if waiting else 1)

    return read
