"""Tuning the paper's rule: its peak and drop thresholds and timing refinement on the
estimates of a filter (coordinate search on the training trials), and the paper's
two-accelerometer filter (method ``paper``) with q_beta chosen on validation trials."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from detector.decision import TIMING_FEATURES, DecisionParams, Detection
from detector.decision.band_power import band_powers
from detector.decision.paper_filter import PaperFilter
from detector.decision.paper_rule import apply_rule, collision_time, run_filter
from detector.estimation.model import ModelParams
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET, WAVELET_NAMES
from paddysim.studies.tuning.noise import choose_paper_noise
from paddysim.studies.tuning.scoring import FAILURES, objective, run_method, score
from paddysim.trial.record import TrialRecord


def rule_detections(cache, d: DecisionParams) -> list[list[Detection]]:
    """The paper's offline rule on precomputed estimates and band powers."""
    out = []
    for tr, est, powers in cache:
        found = apply_rule(tr.imu.t, tr.imu.motor, powers, d)
        t_end = float(tr.imu.t[-1])
        out.append(
            [
                Detection(
                    t_collision_s=collision_time(tr.imu.t, est.a_x, c.t_peak, d),
                    t_decision_s=t_end,
                    strength=c.height_db,
                )
                for c in found
            ]
        )
    return out


def tune_rule(profile: Profile, train: Sequence[TrialRecord], wavelet: str) -> DecisionParams:
    """Peak and drop thresholds, then the timing refinement, for the gyro-aided filter
    (method ``paper-gyro``: the profile's top-level model)."""
    return tune_rule_for(
        profile.model, profile.use_gyro, profile.decision_for(wavelet), train, wavelet
    )[0]


#: The rule's grids: peak threshold (dB re the series variance), beta drop (dB), the
#: timing refinement's search windows (s before, after the peak), and coordinate passes.
RULE_PEAK_DB = (-24.0, -18.0, -12.0, -9.0, -6.0)


RULE_DROP_DB = (2.0, 4.0, 6.0)


RULE_SEARCH_WINDOWS_S = ((2.0, 0.5), (1.0, 0.5), (1.0, 1.0), (0.5, 1.5))


RULE_SEARCH_PASSES = 2


def tune_rule_for(
    model: ModelParams,
    use_gyro: bool,
    start: DecisionParams,
    train: Sequence[TrialRecord],
    wavelet: str,
) -> tuple[DecisionParams, float]:
    """Peak and drop thresholds, then the timing refinement (smoothing, search window, lag)
    of the paper's rule on the estimates of the filter ``model`` (gyro row when
    ``use_gyro``); returns the rule and its training objective."""
    cache = []
    for tr in train:
        est = run_filter(tr.imu, model, use_gyro=use_gyro)
        cache.append((tr, est, band_powers(est.a_x, est.beta, tr.imu.dt, wavelet=wavelet)))
    best, best_obj = start, -np.inf
    lobe_s = 2.0 * np.pi / model.omega_p  # s, the model's lobe period

    def consider(d: DecisionParams) -> None:
        nonlocal best, best_obj
        d = recentre_lag(cache, d)
        agg = score(train, rule_detections(cache, d), "paper", wavelet, "offline")
        if objective(agg) > best_obj:
            best, best_obj = d, objective(agg)

    # Coordinate search: the thresholds, the timing refinement, then the thresholds again
    # with the refined timing (one pass stopped in a local optimum: with the default timing
    # a low peak threshold finds contacts but times them outside the hit window, so the
    # first pass kept a high threshold that the refined timing no longer needs)
    base = DecisionParams.for_wavelet(wavelet)
    for sweep_pass in range(RULE_SEARCH_PASSES):
        for peak_db, drop_db in itertools.product(RULE_PEAK_DB, RULE_DROP_DB):
            fields_from = base if sweep_pass == 0 else best
            consider(replace(fields_from, accel_peak_db=peak_db, beta_drop_db=drop_db))
        for timing, smooth, search in itertools.product(
            TIMING_FEATURES, (0.5, 0.75, lobe_s, 1.0), RULE_SEARCH_WINDOWS_S
        ):
            consider(replace(best, timing=timing, smooth_s=float(smooth), onset_search_s=search))
    print(
        f"  {'paper-gyro' if use_gyro else 'paper'}/{wavelet}: peak {best.accel_peak_db:g} dB, "
        f"drop {best.beta_drop_db:g} dB, "
        f"timing {best.timing}, smooth {best.smooth_s:.2f} s, search {best.onset_search_s}, "
        f"lag {best.decel_lag_s:.2f} s -> {best_obj:+.2f}"
    )
    return best, best_obj


def recentre_lag(cache, d: DecisionParams) -> DecisionParams:
    """Shift ``decel_lag_s`` by the median timing error of the near hits (within 1.5 s)."""
    errors = []
    for (tr, _, _), dets in zip(cache, rule_detections(cache, d), strict=True):
        if tr.t_contact_s is None or not dets:
            continue
        e = min((x.t_collision_s - tr.t_contact_s for x in dets), key=abs)
        if abs(e) <= 1.5:
            errors.append(e)
    return replace(d, decel_lag_s=float(d.decel_lag_s + np.median(errors))) if errors else d


#: Collision-force random-walk intensities q_beta (1/s^3) tried with the rule's tuning.
PAPER_Q_BETA_GRID = (1.0, 10.0, 100.0)


def paper_rule_candidates(
    model: ModelParams, train: Sequence[TrialRecord], wavelet: str
) -> list[tuple[ModelParams, DecisionParams, float]]:
    """Per q_beta of :data:`PAPER_Q_BETA_GRID`: the paper filter with that q_beta, its rule
    tuned on the training trials for ``wavelet`` and the training objective (a q_beta whose
    filter diverges on a training trial is dropped)."""
    out = []
    for q_beta in PAPER_Q_BETA_GRID:
        m = replace(model, q_beta=q_beta)
        try:
            d, obj = tune_rule_for(m, False, DecisionParams.for_wavelet(wavelet), train, wavelet)
        except ValueError as exc:  # the filter diverged on a training trial: not a candidate
            print(f"  paper/{wavelet}: q_beta {q_beta:g} skipped ({exc})")
            continue
        out.append((m, d, obj))
    if not out:
        raise ValueError(f"the paper filter diverges at every q_beta of {PAPER_Q_BETA_GRID}")
    return out


def paper_rule_objective(
    model: ModelParams, decision: DecisionParams, trials: Sequence[TrialRecord], wavelet: str
) -> float:
    """:func:`objective` of the paper's rule offline with the filter ``model`` (X', Z') and
    ``decision`` on ``trials`` (-inf when the filter diverges on one)."""
    prof = Profile(
        name="candidate", paper_filter=PaperFilter(model=model, decision={wavelet: decision})
    )
    failed = len(FAILURES)
    dets = run_method(trials, prof, "paper", wavelet, "offline")
    if len(FAILURES) > failed:
        del FAILURES[failed:]
        return -math.inf
    return objective(score(trials, dets, "paper", wavelet, "offline"))


def tune_paper_rule(
    model: ModelParams,
    train: Sequence[TrialRecord],
    wavelet: str,
    val: Sequence[TrialRecord] | None = None,
) -> tuple[ModelParams, DecisionParams, float]:
    """q_beta of the paper filter and its rule's thresholds and timing for ``wavelet``: the
    rule tuned on the training trials per q_beta (:func:`paper_rule_candidates`), the
    candidate chosen by :func:`objective` on the validation trials ``val`` (on the training
    objective without them).  Returns the model, the rule and the choosing objective."""
    cands = paper_rule_candidates(model, train, wavelet)
    if val:
        cands = [(m, d, paper_rule_objective(m, d, val, wavelet)) for m, d, _ in cands]
    for m, _, obj in cands:
        print(f"  paper/{wavelet}: q_beta {m.q_beta:g} -> {'validation' if val else 'training'} "
              f"{obj:+.3f}")  # fmt: skip
    return max(cands, key=lambda c: c[2])


def tune_paper_filter(
    train: Sequence[TrialRecord],
    val: Sequence[TrialRecord] | None = None,
    base: ModelParams | None = None,
) -> PaperFilter:
    """The paper's filter (method ``paper``): its noise by the Fig. 7(a) criterion on the
    0 mm training trials (:func:`choose_paper_noise`), then q_beta and the Paul rule
    (:func:`tune_paper_rule`: tuned on training, q_beta chosen on the validation trials
    ``val``; Paul is the paper's wavelet), then the other wavelets' rules on training."""
    zero = [tr for tr in train if tr.height_mm == 0]
    model, noise = choose_paper_noise(zero, base)
    print(
        f"  paper filter: q_a {noise['q_a']:g}, q_theta {noise['q_theta']:g}: follow ratio "
        f"worst {noise['ratio_worst']:.3f}, median {noise['ratio_median']:.3f} "
        f"({len(zero)} 0 mm trials)"
    )
    model, paul, obj = tune_paper_rule(model, train, DEFAULT_WAVELET, val)
    decision = {DEFAULT_WAVELET: paul}
    for w in WAVELET_NAMES:
        if w != DEFAULT_WAVELET:
            decision[w] = tune_rule_for(model, False, DecisionParams.for_wavelet(w), train, w)[0]
    return PaperFilter(
        model=model,
        decision=decision,
        provenance={
            "method": "experiments/tune_detector.py: tune_paper_filter",
            "measurements": "X' and Z' specific force only (no gyro)",
            "noise": noise,
            "q_beta": {
                "grid": list(PAPER_Q_BETA_GRID),
                "chosen": model.q_beta,
                "chosen_on": "validation" if val else "training",
            },
            "rule_objective": obj,
            "training_trials": len(train),
            "validation_trials": len(val) if val else 0,
        },
    )
