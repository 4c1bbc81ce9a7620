"""The fast classifier (method ``logistic``): causal window features and sample labels of
the tuning trials, the fit on training trials and the choice of its L2 weight and alarm
logic on validation trials."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import replace

import numpy as np

from detector.decision import Detection
from detector.decision.features import WindowFeatures, feature_names
from detector.decision.logistic import (
    AlarmLogic,
    LogisticParams,
    fit_standardised_logistic,
    probability,
)
from detector.profiles import Profile
from paddysim.evaluation.metrics import ScoringParams
from paddysim.studies.tuning.scoring import score, target_objective
from paddysim.trial.record import TrialRecord

POSITIVE_S = (0.15, 1.0)  # s after contact: samples labelled "contact within the last second"


NEGATIVE_BEFORE_S = 0.25  # s, samples this long before contact (and no-contact trials): 0


def feature_rows(n: int, d: int, rows: Iterable[np.ndarray | None]) -> np.ndarray:
    """(n, d) feature matrix of one trial from its n per-sample ``rows`` (NaN where None)."""
    F = np.full((n, d), np.nan)
    for k, f in enumerate(rows):
        if f is not None:
            F[k] = f
    return F


def trial_features(trials: Sequence[TrialRecord], profile: Profile) -> list[np.ndarray]:
    """Causal features per sample, (N, d) per trial (NaN rows where there are none)."""
    out = []
    names = feature_names(profile.features)
    for tr in trials:
        wf, imu = WindowFeatures(tr.imu.dt, profile.features), tr.imu
        rows = (wf.push(imu.accel[k], imu.gyro[k], float(imu.motor[k])) for k in range(imu.n))
        out.append(feature_rows(imu.n, len(names), rows))
    return out


def sample_labels(
    tr: TrialRecord,
    F: np.ndarray,
    positive_s: tuple[float, float] = POSITIVE_S,
    negative_before_s: float = NEGATIVE_BEFORE_S,
) -> np.ndarray:
    """1 in [t_c + positive_s], 0 before t_c - negative_before_s or without contact, -1
    else (or where ``F`` has no features); s."""
    t = tr.imu.t
    ok = ~np.isnan(F[:, 0])
    y = np.full(t.size, -1)
    if tr.t_contact_s is None:
        y[ok] = 0
        return y
    y[ok & (t < tr.t_contact_s - negative_before_s)] = 0
    y[ok & (t >= tr.t_contact_s + positive_s[0]) & (t <= tr.t_contact_s + positive_s[1])] = 1
    return y


def logistic_detections(trials, Fs, params: LogisticParams) -> list[list[Detection]]:
    """The classifier's alarms (the same :class:`AlarmLogic` as the online detector)."""
    out = []
    for tr, F in zip(trials, Fs, strict=True):
        ok = ~np.isnan(F[:, 0])
        p = np.full(F.shape[0], np.nan)
        p[ok] = probability(F[ok], params)
        alarm = AlarmLogic(tr.imu.dt, params)
        dets = []
        for t, pk, u in zip(tr.imu.t.tolist(), p.tolist(), tr.imu.motor.tolist(), strict=True):
            d = alarm.update(t, None if np.isnan(pk) else pk, u)
            if d is not None:
                dets.append(d)
        out.append(dets)
    return out


def choose_lag(trials, Fs, params: LogisticParams) -> float:
    """The lag_s that puts most first alarms' estimates inside the hit window (training)."""
    sp = ScoringParams()
    lat = np.array(
        [
            d[0].t_decision_s - tr.t_contact_s
            for tr, d in zip(
                trials, logistic_detections(trials, Fs, replace(params, lag_s=0.0)), strict=True
            )
            if tr.t_contact_s is not None and d
        ]
    )
    if lat.size == 0:
        return params.lag_s
    # s, >= 0: an estimate after its own decision is impossible online (LogisticParams
    # refuses it, as the scorer refuses a plug-in's)
    lags = np.arange(0.0, 1.0, 0.05)
    centre = np.median(lat) - 0.5 * (sp.late_tolerance_s - sp.early_tolerance_s)
    hits = [
        np.sum((lat - c >= -sp.early_tolerance_s) & (lat - c <= sp.late_tolerance_s))
        - 1e-3 * abs(c - centre)
        for c in lags
    ]
    return float(np.round(lags[int(np.argmax(hits))], 3))


def fit_params(names: tuple[str, ...], X: np.ndarray, Y: np.ndarray, l2: float) -> LogisticParams:
    """The classifier fitted (:func:`fit_standardised_logistic`, L2 weight ``l2``) on the
    labelled rows of features ``X`` (N, d) and labels ``Y`` (N,; -1: not labelled), with
    the default alarm logic."""
    keep = Y >= 0
    mean, std, w, b = fit_standardised_logistic(X[keep], Y[keep], l2=l2)
    return LogisticParams(
        feature_names=names,
        mean=tuple(mean.tolist()),
        std=tuple(std.tolist()),
        weights=tuple(w.tolist()),
        bias=b,
    )


def alarm_params(
    base: LogisticParams,
    p_on: float,
    n_confirm: int,
    rearm_s: float,
    train: Sequence[TrialRecord],
    Ftr: Sequence[np.ndarray],
) -> LogisticParams:
    """``base`` with one candidate alarm logic (``p_off`` = min(0.2, ``p_on``)) and the
    lag :func:`choose_lag` finds for it on the training trials."""
    prm = replace(base, p_on=p_on, n_confirm=n_confirm, p_off=min(0.2, p_on), rearm_s=rearm_s)
    return replace(prm, lag_s=choose_lag(train, Ftr, prm))


def tune_logistic(
    profile: Profile, train: Sequence[TrialRecord], val: Sequence[TrialRecord]
) -> tuple[LogisticParams, dict]:
    """Fit on training trials; choose L2 and the alarm logic on validation trials."""
    names = feature_names(profile.features)
    Ftr, Fva = trial_features(train, profile), trial_features(val, profile)
    X = np.vstack(Ftr)
    Y = np.concatenate([sample_labels(tr, F) for tr, F in zip(train, Ftr, strict=True)])
    best, best_obj, record = None, -np.inf, {}
    for l2 in (1e-4, 1e-3, 1e-2):
        base = fit_params(names, X, Y, l2)
        for p_on, n_confirm, rearm in itertools.product(
            (0.3, 0.4, 0.5, 0.6, 0.7), (1, 2, 3, 5), (3.0, 6.0, 12.0)
        ):
            prm = alarm_params(base, p_on, n_confirm, rearm, train, Ftr)
            agg = score(val, logistic_detections(val, Fva, prm), "logistic", "-", "online")
            if target_objective(agg) > best_obj:
                best, best_obj = prm, target_objective(agg)
                record = {"l2": l2, "validation": agg.to_dict(), "objective": best_obj}
    assert best is not None
    print(
        f"  logistic: l2 {record['l2']:g}, p_on {best.p_on:g}, n_confirm {best.n_confirm}, "
        f"rearm {best.rearm_s:g} s, lag {best.lag_s:.2f} s -> validation {best_obj:+.3f}"
    )
    record.update(
        training_samples=int((Y >= 0).sum()),
        positive_samples=int((Y == 1).sum()),
        label_window_s=list(POSITIVE_S),
        negative_before_s=NEGATIVE_BEFORE_S,
    )
    return best, record
