"""The wheel-aware online detector (method ``wheel-logistic``): its trials, features and
labels, the fit on training trials and the choice of its baseline, L2 weight and alarm
logic on validation trials.

Trials: the tuning study's training and validation sets (:func:`plan_sets`, 0-60 mm with
no-obstacle trials) and the risk study's (:mod:`paddysim.studies.risk_trials`, 30-70 mm,
more contacts), nominal and perturbed, run-ups drawn, all from the trial cache; the test
block is its own (:func:`paddysim.studies.tuning.trials.wheel_test_specs`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from detector.decision.logistic import LogisticParams
from detector.decision.wheel_features import (
    WheelFeatureParams,
    WheelFeatures,
    wheel_feature_names,
)
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from paddysim.evaluation.metrics import MethodScore
from paddysim.markdown import md_table
from paddysim.physics.params import RUN_UP_RANGE_M
from paddysim.physics.runup import RUN_UP_BANDS_M, run_up_band
from paddysim.studies import risk_trials
from paddysim.studies.tuning.logistic import (
    alarm_params,
    feature_rows,
    fit_params,
    logistic_detections,
    sample_labels,
)
from paddysim.studies.tuning.scoring import latency_objective, run_method, score
from paddysim.studies.tuning.tables import cell
from paddysim.studies.tuning.trials import TUNE_RECORD_KEYS, plan_sets, simulate
from paddysim.trial.cache import open_cache
from paddysim.trial.provenance import cache_fingerprints
from paddysim.trial.record import TrialRecord

#: s after the first touch: samples labelled "contact began within the last second" (the
#: earliest part of the contact, so the classifier learns the first touch, not the push)
POSITIVE_S = (0.05, 1.0)
NEGATIVE_BEFORE_S = 0.25  # s, samples this long before contact (and no-contact trials): 0

#: The baselines tried (training fit, validation choice; the first is the code default):
#: harmonics of the phase cycle, its lobes, the forgetting time constant, s.  Measured on
#: the validation trials before this grid: a two-lobe cycle, a gap of 0.4 s or a weaker
#: prior (1.0) were worse, and the IMU-only method's window features added nothing.
BASELINE_GRID = (
    {},
    {"tau_s": 4.0},
    {"harmonics": (1, 2, 3)},
)
L2_GRID = (1e-4, 1e-3, 1e-2)
#: The alarm logic tried on validation: p_on, n_confirm, rearm_s.
ALARM_GRID = tuple(
    itertools.product((0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9), (1, 2, 3), (3.0, 6.0, 12.0))
)


#: The fields of a score kept in the profile's provenance (the docs hold the tables).
BRIEF_FIELDS = (
    "n_trials",
    "contact_trials",
    "detection_rate",
    "false_alarms_per_trial",
    "latency_median_s",
    "latency_p95_s",
    "timing_error_median_s",
)


def brief(agg: MethodScore) -> dict[str, float | int | None]:
    """The :data:`BRIEF_FIELDS` of a score."""
    return {k: getattr(agg, k) for k in BRIEF_FIELDS}


def wheel_objective(agg: MethodScore) -> float:
    """The wheel-aware detector's targets as one number: rate - 5 x FA/trial - latency
    excess over 0.45 s (median) and 0.75 s (p95) - 0.05 x median latency (s)."""
    return latency_objective(agg, fa_weight=5.0, median_s=0.45, p95_s=0.75)


def _risk_records(split: str, cache: Path) -> list[TrialRecord]:
    """The risk study's trials of ``split`` ("train", "val") as tuning records."""
    trials = open_cache(cache, cache_fingerprints())
    out = []
    for job in tqdm(risk_trials.trial_jobs(split), desc=f"risk {split}", unit="trial"):
        config = risk_trials.trial_config(job.height_mm, job.perturbed)
        stored = trials.trial(config, job.seed, TUNE_RECORD_KEYS)
        rec = TrialRecord.from_cache(
            stored, height_mm=job.height_mm, seed=job.seed, perturbed=job.perturbed
        )
        out.append(replace(rec, gt=None))
    return out


def wheel_trial_sets(cache: Path) -> dict[str, list[TrialRecord]]:
    """The training and validation trials (tuning and risk studies' sets, from ``cache``)."""
    sets = plan_sets(True)
    return {
        "training": simulate(sets["training"], 1, cache, "training")
        + _risk_records("train", cache),
        "validation": simulate(sets["validation"], 1, cache, "validation")
        + _risk_records("val", cache),
    }


def wheel_trial_features(
    trials: Sequence[TrialRecord], params: WheelFeatureParams
) -> list[np.ndarray]:
    """Causal features per sample, (N, d) per trial (NaN rows where there are none)."""
    names = wheel_feature_names(params)
    out = []
    for tr in trials:
        imu = tr.imu
        if imu.wheels is None:
            raise ValueError(f"trial {tr.label} has no wheel channels")
        wf = WheelFeatures(imu.dt, params)
        rows = (
            wf.push(imu.accel[k], imu.gyro[k], float(imu.motor[k]), imu.wheels.sample(k))
            for k in range(imu.n)
        )
        out.append(feature_rows(imu.n, len(names), rows))
    return out


def wheel_labels(tr: TrialRecord, F: np.ndarray) -> np.ndarray:
    """The sample labels (:func:`~paddysim.studies.tuning.logistic.sample_labels`) with
    this method's positive window :data:`POSITIVE_S`."""
    return sample_labels(tr, F, POSITIVE_S, NEGATIVE_BEFORE_S)


def tune_wheel(
    train: Sequence[TrialRecord], val: Sequence[TrialRecord]
) -> tuple[WheelFeatureParams, LogisticParams, dict]:
    """Fit on training trials; choose the baseline, L2 and the alarm logic on validation."""
    best: tuple[WheelFeatureParams, LogisticParams] | None = None
    best_obj, record = -np.inf, {}
    for grid in BASELINE_GRID:
        fp = replace(WheelFeatureParams(), **grid)
        names = wheel_feature_names(fp)
        Ftr, Fva = wheel_trial_features(train, fp), wheel_trial_features(val, fp)
        X = np.vstack(Ftr)
        Y = np.concatenate([wheel_labels(tr, F) for tr, F in zip(train, Ftr, strict=True)])
        for l2 in L2_GRID:
            base = fit_params(names, X, Y, l2)
            for p_on, n_confirm, rearm in ALARM_GRID:
                prm = alarm_params(base, p_on, n_confirm, rearm, train, Ftr)
                dets = logistic_detections(val, Fva, prm)
                agg = score(val, dets, "wheel-logistic", "-", "online")
                obj = wheel_objective(agg)
                if obj > best_obj:
                    best, best_obj = (fp, prm), obj
                    record = {
                        "baseline": {
                            k: list(v) if isinstance(v, tuple) else v for k, v in grid.items()
                        },
                        "l2": l2,
                        "validation": brief(agg),
                        "objective": obj,
                    }
        print(f"  wheel-logistic: baseline {grid} -> best so far {best_obj:+.3f}", flush=True)
    assert best is not None
    fp, prm = best
    record.update(
        training_trials=len(train),
        validation_trials=len(val),
        label_window_s=list(POSITIVE_S),
        negative_before_s=NEGATIVE_BEFORE_S,
    )
    return fp, prm, record


#: The methods of the wheel study's held-out tables: the negative control, the IMU-only
#: online default and the wheel-aware method (others are appended when registered).
WHEEL_ROWS = ("clock", "logistic", "wheel-logistic")
#: s, one sample at the simulator's 20 Hz (latencies are also given in samples)
SAMPLE_S = 0.05


def wheel_held_out(
    profile: Profile, test: Sequence[TrialRecord], methods: Sequence[str] = WHEEL_ROWS
) -> dict[str, MethodScore]:
    """Every method (online, the default wavelet) on the test trials: key
    ``method/group`` for the groups all, nominal, perturbed, each height (``h<mm>``) and
    each run-up band (:data:`paddysim.physics.runup.RUN_UP_BANDS_M`)."""
    groups: dict[str, list[int]] = {
        "all": list(range(len(test))),
        "nominal": [k for k, t in enumerate(test) if not t.perturbed],
        "perturbed": [k for k, t in enumerate(test) if t.perturbed],
    }
    for h in sorted({t.height_mm for t in test}):
        groups[f"h{h:g}"] = [k for k, t in enumerate(test) if t.height_mm == h]
    for band in RUN_UP_BANDS_M:
        groups[band] = [k for k, t in enumerate(test) if run_up_band(t.run_up_m) == band]
    out: dict[str, MethodScore] = {}
    for method in tqdm(methods, desc="held-out", unit="method"):
        dets = run_method(test, profile, method, DEFAULT_WAVELET, "online")
        for name, sel in groups.items():
            if sel:
                out[f"{method}/{name}"] = score(
                    [test[k] for k in sel], [dets[k] for k in sel], method, "-", "online"
                )
    return out


def _cells(s: MethodScore | None) -> list[str]:
    if s is None:
        return ["-"] * 5
    med, p95 = s.latency_median_s, s.latency_p95_s
    return [
        cell(s.detection_rate),
        cell(s.false_alarms_per_trial, ".3f"),
        cell(med),
        cell(p95),
        "-" if med is None or p95 is None else f"{med / SAMPLE_S:.1f} / {p95 / SAMPLE_S:.1f}",
    ]


def wheel_markdown(results: dict[str, MethodScore], test: Sequence[TrialRecord]) -> str:
    """The held-out tables of the wheel study: per method overall, nominal and
    perturbed; per height; per run-up band (detection, false alarms per trial, latency
    after the first touch median and p95, s and samples)."""
    methods = list(dict.fromkeys(k.split("/")[0] for k in results))
    head = ["method", "trials", "detection", "FA/trial", "latency median s", "p95 s",
            "median / p95 samples"]  # fmt: skip
    n_nom = sum(not t.perturbed for t in test)
    seeds = sorted(t.seed for t in test)
    parts = [
        f"Test seeds {seeds[0]}-{seeds[-1]} (blocks `wheel_detector_test_*`: {len(test)} "
        f"trials, {n_nom} nominal, {len(test) - n_nom} perturbed, run-ups drawn in "
        f"{RUN_UP_RANGE_M[0]:.2f}-{RUN_UP_RANGE_M[1]:.2f} m, "
        f"{sum(t.t_contact_s is None for t in test)} without obstacle), online, scored "
        "once; latency = decision time - first touch (one sample = 50 ms).",
    ]
    for groups, title in (
        (("all", "nominal", "perturbed"), "physics"),
        (tuple(g for g in _group_names(results) if g.startswith("h")), "ridge height, mm"),
        (tuple(RUN_UP_BANDS_M), "run-up band"),
    ):
        rows = []
        for g in groups:
            for m in methods:
                s = results.get(f"{m}/{g}")
                if s is None:
                    continue
                label = g[1:] if g.startswith("h") else g
                if g in RUN_UP_BANDS_M:
                    lo, hi = RUN_UP_BANDS_M[g]
                    label = f"{g} ({lo:.2f}-{hi:.2f} m)"
                rows.append([f"{m} ({label})", str(s.n_trials), *_cells(s)])
        parts += ["", f"By {title}:", "", md_table(head, rows)]
    return "\n".join(parts)


def _group_names(results: dict[str, MethodScore]) -> list[str]:
    return list(dict.fromkeys(k.split("/", 1)[1] for k in results))
