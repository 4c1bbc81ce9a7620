"""Identifying the detector's filters on tuning trials: the gyro-aided model by maximum
likelihood of the EKF innovations (:mod:`detector.estimation.identify`) and its process noise for
detection, and the paper filter's noise by the paper's Fig. 7(a) criterion (the smoothest
a_x estimate that still follows X')."""

from __future__ import annotations

import itertools
import math
import pickle
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from detector.decision.paper_filter import FOLLOW_CRITERION, FollowCriterion, follow_ratio
from detector.decision.paper_rule import run_filter
from detector.estimation.identify import DEFAULT_FIT, IdentificationResult, identify
from detector.estimation.model import ModelParams
from detector.fileio import atomic_path
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import ImuTrace
from paddysim.studies.tuning.scoring import FAILURES, objective, run_method, score
from paddysim.trial.record import TrialRecord
from paddysim.trial.stamp import physics_fingerprint


def identify_model(trials: Sequence[TrialRecord], cache: Path) -> IdentificationResult:
    """Noise intensities at the default dynamics, then dynamics and noise together (cached
    under the physics fingerprint)."""
    path = cache / f"identification_{physics_fingerprint()}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    fit = _identify([tr.imu for tr in trials])
    with atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(fit))
    return fit


def _identify(traces: list[ImuTrace]) -> IdentificationResult:
    noise = ("q_a", "q_z", "q_theta", "r_accel", "r_gyro")
    first = identify(traces, use_gyro=True, fit=noise)
    return identify(traces, use_gyro=True, initial=first.params, fit=DEFAULT_FIT + noise)


def tune_filter(base: Profile, train: Sequence[TrialRecord]) -> Profile:
    """Process noise of the gyro-aided filter (method ``paper-gyro``) for detection (the
    identified q_a lets a_x follow every lobe impact)."""
    model = base.model
    best, best_obj = base, -np.inf
    for qa, q_beta, r in itertools.product((1.0, 1e-2, 1e-4), (1.0, 10.0, 100.0), (1.0, 0.25)):
        m = replace(model, q_a=model.q_a * qa, q_beta=q_beta, r_accel=model.r_accel * r)
        prof = replace(base, model=m)
        failed = len(FAILURES)
        dets = run_method(train, prof, "paper-gyro", DEFAULT_WAVELET, "offline")
        if len(FAILURES) > failed:  # the filter diverged on a training trial: not a candidate
            del FAILURES[failed:]
            continue
        agg = score(train, dets, "paper-gyro", DEFAULT_WAVELET, "offline")
        if objective(agg) > best_obj:
            best, best_obj = prof, objective(agg)
    m = best.model
    print(
        f"  filter: q_a {m.q_a:.3g}, q_beta {m.q_beta:g}, r_accel {m.r_accel:.3g} "
        f"-> {best_obj:+.2f}"
    )
    return best


#: Noise grid of the paper's filter (continuous intensities): q_a in m^2/s^5 (a_x's
#: random walk: how fast the estimate may follow X'), q_theta in rad^2/s^3 (the pitch's
#: forcing: small = a stiff pitch that leaves X' to a_x).  Ordered smoothest first.
PAPER_NOISE_GRID = {"q_a": (0.03, 0.1, 0.3, 1.0, 3.0, 10.0), "q_theta": (1e-2, 1e-4, 1e-6)}


def follow_ratios(trials: Sequence[TrialRecord], model: ModelParams) -> np.ndarray:
    """RMS(a_x_hat - X') / RMS(X') (1) of the two-accelerometer filter ``model`` on each
    trial (:func:`detector.decision.paper_filter.follow_ratio`); NaN where the filter diverges."""
    out = []
    for tr in trials:
        try:
            est = run_filter(tr.imu, model, use_gyro=False)
            out.append(follow_ratio(est.a_x, tr.imu.accel[:, 0]))
        except ValueError:
            out.append(math.nan)
    return np.array(out)


def choose_paper_noise(
    zero: Sequence[TrialRecord],
    base: ModelParams | None = None,
    criterion: FollowCriterion = FOLLOW_CRITERION,
) -> tuple[ModelParams, dict]:
    """The paper filter's noise by the paper's Fig. 7(a) criterion, on no-obstacle trials.

    Over :data:`PAPER_NOISE_GRID` (smoothest first: q_a ascending, then q_theta
    descending), the first candidate whose worst trial has RMS(a_x_hat - X') / RMS(X') <=
    ``criterion.max_ratio``: the smoothest ``a_x`` estimate that still follows X'.  ``base``
    holds the drive and pitch dynamics (default: the paper's placeholders, ModelParams()).

    Raises:
        ValueError: a trial has contact, or no candidate meets the criterion.
    """
    if any(tr.t_contact_s is not None or tr.height_mm != 0 for tr in zero):
        raise ValueError("the paper filter's noise is chosen on no-obstacle trials only")
    base = base if base is not None else ModelParams()
    grid = []
    for q_a, q_theta in itertools.product(PAPER_NOISE_GRID["q_a"], PAPER_NOISE_GRID["q_theta"]):
        model = replace(base, q_a=q_a, q_theta=q_theta)
        ratios = follow_ratios(zero, model)
        worst = float(np.max(ratios)) if np.all(np.isfinite(ratios)) else math.inf
        grid.append({"q_a": q_a, "q_theta": q_theta, "worst": worst, "ratios": ratios})
        if worst <= criterion.max_ratio:
            record = {
                "criterion": f"max over trials of RMS(a_x_hat - X') / RMS(X') <= "
                f"{criterion.max_ratio:g} (paper Fig. 7(a): the a_x estimate follows X')",
                "max_ratio": criterion.max_ratio,
                "trials": [tr.label for tr in zero],
                "ratio_worst": worst,
                "ratio_median": float(np.median(ratios)),
                "q_a": q_a,
                "q_theta": q_theta,
                "grid": {k: list(v) for k, v in PAPER_NOISE_GRID.items()},
                "tried": [[g["q_a"], g["q_theta"], g["worst"]] for g in grid],
            }
            return model, record
    raise ValueError(
        f"no noise of {PAPER_NOISE_GRID} lets a_x follow X' within {criterion.max_ratio:g} "
        f"(best worst ratio {min(g['worst'] for g in grid):.3f})"
    )
