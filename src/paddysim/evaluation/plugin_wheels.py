"""The wheel channels for a plug-in detector (``paddysim score --detector``), when it asks.

A detector whose ``push`` has a parameter named ``wheels`` (positional-or-keyword or
keyword-only; a bare ``**kwargs`` does not count, so existing detectors never see a new
argument) is called ``push(t, accel, gyro, u_m, wheels=w)`` with ``w`` =
``(speed_left, speed_right, effort_left, effort_right)`` (rad/s, rad/s, N m, N m: the
encoder speeds and the motor torques from the measured currents, see
:class:`detector.wheels.WheelChannels`), or ``None`` when the recording has no wheel
channels.  Every other detector keeps the four-argument call.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from detector.trace import ImuTrace

#: The keyword a plug-in's ``push`` declares to receive the wheel channels.
WHEELS_KEYWORD = "wheels"
_ACCEPTING = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def accepts_wheels(push: Callable[..., Any]) -> bool:
    """True when ``push`` declares a ``wheels`` parameter (see the module docstring)."""
    try:
        parameters = inspect.signature(push).parameters
    except (TypeError, ValueError):  # no signature (a builtin or C callable): the old call
        return False
    p = parameters.get(WHEELS_KEYWORD)
    return p is not None and p.kind in _ACCEPTING


def wheel_keyword(push: Callable[..., Any], trace: ImuTrace) -> Callable[[int], dict[str, Any]]:
    """The extra keyword arguments of ``push`` at sample ``k``: ``{}`` for a detector
    without a ``wheels`` parameter, else ``{"wheels": (4 floats) or None}``."""
    if not accepts_wheels(push):
        return lambda _k: {}
    wheels = trace.wheels
    if wheels is None:
        return lambda _k: {WHEELS_KEYWORD: None}
    return lambda k: {WHEELS_KEYWORD: wheels.sample(k)}
