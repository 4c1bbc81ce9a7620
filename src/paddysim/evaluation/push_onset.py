"""The physics of the first touch: when the ridge's push becomes sustained.

The first contact is usually one lobe strike, after which contact is often lost again
and the next lobe re-engages about half a second later (docs/scoring.md "Latency in
samples and from the push").  The **sustained-push onset** of a trial is the first
instant ``t_p >= t_contact`` after which the true ridge force stays above
``fraction`` (0.1) of the robot's weight for ``hold_s`` (0.25 s): the simulator's ridge
normal force (the sum over robot-ridge contacts, ``/ground_truth/ridge_normal``, the
series the contact time is defined on).  ``t_p - t_contact`` is physics, not any
method's: no detector that waits for a sustained load can decide before ``t_p``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from detector.sensor import STANDARD_GRAVITY
from detector.trace import FloatArray


@dataclass(frozen=True, kw_only=True)
class PushOnsetParams:
    """The sustained-push rule [design: the first-touch analysis, docs/model.md]."""

    fraction: float = 0.1  # 1, of the robot's weight
    hold_s: float = 0.25  # s, the force stays above it this long


def push_onset(
    t: FloatArray,
    force: FloatArray,
    t_contact_s: float | None,
    weight_n: float,
    params: PushOnsetParams | None = None,
) -> float | None:
    """The sustained-push onset, s (None: no contact, or the force never stays above
    the level for ``hold_s`` after contact).

    Args:
        t: times of the force series, s (increasing).
        force: the ridge's normal force, N, shape of ``t``.
        t_contact_s: the trial's contact time, s.
        weight_n: the robot's weight, N.
    """
    if t_contact_s is None:
        return None
    p = params if params is not None else PushOnsetParams()
    t = np.asarray(t, dtype=float)
    above = np.asarray(force, dtype=float) > p.fraction * weight_n
    above &= t >= t_contact_s
    # runs of samples above the level: the first one lasting hold_s
    edges = np.diff(np.concatenate(([0], above.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    for i, j in zip(starts, ends, strict=True):
        if t[j] - t[i] >= p.hold_s:
            return float(t[i])
    return None


def trial_push_onset(gt: dict[str, Any], t_contact_s: float | None, mass_kg: float) -> float | None:
    """:func:`push_onset` of a trial's ground truth (``/ground_truth/ridge_normal`` as
    read by :func:`paddysim.trial.mcap_file.read_ground_truth`, or the cache's series on
    ``t``); None without that series."""
    if "ridge_normal" not in gt:
        return None
    t = gt.get("ridge_normal_t", gt.get("t"))
    if t is None:
        return None
    return push_onset(
        t,
        np.asarray(gt["ridge_normal"], dtype=float).ravel(),
        t_contact_s,
        mass_kg * STANDARD_GRAVITY,
    )
