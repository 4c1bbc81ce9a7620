"""How good the stranding-risk estimate is, against the simulator's stranded flag.

Per trial, the risk estimate (``detector.assessment.risk``) of the detection that hit the contact
(see :mod:`paddysim.evaluation.metrics`) gives ``p_stranded`` at ``t_risk_s``; the label is the
trial's ``stranded`` outcome.  Over trials:

* ROC AUC: the probability that a stranded trial gets a higher ``p_stranded`` than a
  trial that crossed (ties count half): the Mann-Whitney U statistic / (n1 n0);
* Brier score: mean of (p_stranded - stranded)^2;
* lead time: when the ground-truth stranding rule (:mod:`paddysim.trial.outcome`, applied at
  every ground-truth sample of the motor-on time as the Gymnasium env applies it) first
  fires, minus ``t_risk_s``, s: positive = the risk was known before the robot was
  stuck by the simulator's own definition;
* reliability: per bin of ``p_stranded``, the mean estimate and the observed stranded
  fraction (the reliability diagram of ``paddysim score --plot``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from detector import stats
from detector.trace import FloatArray
from paddysim.trial.outcome import OutcomeParams, StrandingWindow

#: Bins of the reliability diagram over [0, 1].
RELIABILITY_BINS = 5


def stranding_fire_time(
    gt: dict[str, FloatArray],
    motor_on_s: float,
    motor_off_s: float,
    params: OutcomeParams | None = None,
) -> float | None:
    """First time (s, IMU time base) the stranding rule holds during the motor-on time.

    ``gt``: :func:`paddysim.trial.mcap_file.read_ground_truth` (``t``, ``pos``,
    ``ridge_normal``, ``ridge_normal_t``).  None when it never fires (or data is missing).
    """
    p = params or OutcomeParams()
    if not {"t", "pos", "ridge_normal", "ridge_normal_t"} <= gt.keys() or gt["t"].size < 2:
        return None
    t = np.asarray(gt["t"], dtype=float)
    x = np.asarray(gt["pos"], dtype=float)[:, 0]
    normal = np.interp(t, gt["ridge_normal_t"], gt["ridge_normal"])
    drive = np.nonzero((t >= motor_on_s) & (t <= motor_off_s))[0]
    if drive.size < 2:
        return None
    window = StrandingWindow(float(np.median(np.diff(t))), p)
    window.clear(float(t[drive[0]]), float(x[drive[0]]))
    for k in drive[1:]:
        if window.push(float(t[k]), float(x[k]), bool(normal[k] > p.contact_threshold)):
            return float(t[k])
    return None


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def roc_auc(labels: Sequence[bool], scores: Sequence[float]) -> float | None:
    """ROC AUC of ``scores`` for ``labels`` (:func:`detector.stats.roc_auc`; None without
    both classes)."""
    y = np.asarray(labels, dtype=float)
    return _finite_or_none(stats.roc_auc(y, np.asarray(scores, dtype=float)))


def brier_score(labels: Sequence[bool], probabilities: Sequence[float]) -> float | None:
    """Mean squared difference between probabilities and 0/1 outcomes
    (:func:`detector.stats.brier`; None if empty)."""
    y = np.asarray(labels, dtype=float)
    return _finite_or_none(stats.brier(y, np.asarray(probabilities, dtype=float)))


@dataclass(frozen=True, kw_only=True)
class ReliabilityBin:
    """One bin of the reliability diagram: p in [lo, hi), its trials and means."""

    lo: float
    hi: float
    n: int
    mean_p: float | None
    observed: float | None


def reliability(
    labels: Sequence[bool], probabilities: Sequence[float], bins: int = RELIABILITY_BINS
) -> list[ReliabilityBin]:
    """Equal-width bins of ``probabilities`` with the observed frequency of ``labels``
    (:func:`detector.stats.reliability`, one bin per row)."""
    rb = stats.reliability(
        np.asarray(labels, dtype=float), np.asarray(probabilities, dtype=float), bins=bins
    )
    return [
        ReliabilityBin(
            lo=float(rb.edges[b]),
            hi=float(rb.edges[b + 1]),
            n=int(rb.count[b]),
            mean_p=float(rb.mean_p[b]) if rb.count[b] else None,
            observed=float(rb.frequency[b]) if rb.count[b] else None,
        )
        for b in range(bins)
    ]
