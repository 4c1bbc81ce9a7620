"""The wheel channels for a plug-in detector (``paddysim score --detector``), when it asks.

A detector whose ``push`` has a parameter named ``wheels`` (positional-or-keyword or
keyword-only; a bare ``**kwargs`` does not count, so existing detectors never see a new
argument) is called ``push(t, accel, gyro, u_m, wheels=w)`` with ``w`` =
``(speed_left, speed_right, effort_left, effort_right)`` (rad/s, rad/s, N m, N m: the
encoder speeds and the motor torques from the measured currents, see
:class:`detector.wheels.WheelChannels`), or ``None`` when the recording has no wheel
channels.  Every other detector keeps the four-argument call
(:func:`detector.decision.accepts_wheels` tells them apart).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from detector.decision import WHEELS_KEYWORD, accepts_wheels
from detector.trace import ImuTrace


def wheel_keyword(push: Callable[..., Any], trace: ImuTrace) -> Callable[[int], dict[str, Any]]:
    """The extra keyword arguments of ``push`` at sample ``k``: ``{}`` for a detector
    without a ``wheels`` parameter, else ``{"wheels": (4 floats) or None}``."""
    if not accepts_wheels(push):
        return lambda _k: {}
    wheels = trace.wheels
    if wheels is None:
        return lambda _k: {WHEELS_KEYWORD: None}
    return lambda k: {WHEELS_KEYWORD: wheels.sample(k)}
