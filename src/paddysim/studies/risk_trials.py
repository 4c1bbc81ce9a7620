"""The stranding-risk models' trials and the steps the risk scripts share.

``experiments/train_risk.py``, ``train_risk_wheels.py``, ``score_speed_ekf.py`` and
``risk_bound.py`` train and score on the same simulated trials: training, validation and
test splits of the seed registry (:mod:`paddysim.seeds`), nominal and perturbed physics,
the run-up drawn.  Here are those splits, the cached trials
(:mod:`paddysim.trial.cache`, one identity with the tuning script's), each trial's matched
detection (the scorer's hit rule, :func:`paddysim.evaluation.metrics.match_detections`),
the signature of the detector parameters the risk features are anchored on, and the
wheels' free-running calibration over flat driving.
"""

from __future__ import annotations

import hashlib
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from tqdm import tqdm

from detector.assessment.risk import RiskFeatureParams, RiskModel, risk_for_trace
from detector.decision import Detection, run_online
from detector.pipeline import WHEEL_METHODS, make_detector
from detector.stats import brier, fit_logistic, roc_auc
from detector.trace import MOTOR_ON_LEVEL, ImuTrace
from paddysim.evaluation.metrics import ScoringParams, match_detections
from paddysim.physics.params import RUN_UP_RANGE_M, Randomization
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.cache import TrialCache, open_cache, same_trial, trial_record
from paddysim.trial.provenance import cache_fingerprints
from paddysim.trial.run import run_trial

T = TypeVar("T")

# Trial sets: (heights mm, trials per height, nominal and perturbed each)
TRAIN_HEIGHTS_MM = (30, 35, 40, 42.5, 45, 47.5, 50, 52.5, 55, 57.5, 60, 65, 70)
TRAIN_PER_HEIGHT = 10
VAL_HEIGHTS_MM = (40, 42.5, 45, 47.5, 50, 52.5, 55, 57.5, 60)
VAL_PER_HEIGHT = 8
TEST_HEIGHTS_MM = (40, 42.5, 45, 47.5, 50, 52.5, 55, 57.5, 60)
TEST_PER_HEIGHT = 10
TEST_EXTRA_AT_50 = 10  # more trials where outcomes mix (AUC within 50 mm)
#: Seeds of this round start this far into each range, seeds no earlier round and no
#: trial of experiments/tune_detector.py simulated: 4000 for the drawn-run-up round,
#: 4750 for the physics round of the box floats and 20 mm cells.
ROUND_OFFSET = 4_750
SEED_BASE = {
    split: seed_range(name).first + ROUND_OFFSET
    for split, name in (("train", "training"), ("val", "validation"), ("test", "test"))
}
#: The test block of the physics round: seed registry blocks ``risk_test_nominal`` /
#: ``_perturbed`` (10 per height, 20 at 50 mm).  Earlier rounds' blocks: 34000-34059 /
#: 39000-39059 (the IMU-only model), then ``risk_wheels_test_*`` (34500 / 39500, the
#: wheel round).
SEED_BASE["test"] = seed_range("risk_test_nominal").first
PERTURBED_OFFSET = 5_000  # perturbed trials: seeds base + 5000 + i (same range)

KNOWN_BY_S = 1.0  # s after the true contact (the risk target)
TRUTH_JITTER_S = 0.1  # s, std of the contact-time error of the "truth" pseudo-detector
MIN_KNOWN = 0.90  # fraction of the matched trials whose risk is known by contact + 1 s


def choose_known(candidates: list[tuple[float, float, T]], study: str) -> T:
    """The payload of the best objective among ``candidates`` ``(known, objective,
    payload)`` whose ``known`` (fraction of validation trials with the estimate by contact
    + KNOWN_BY_S) is at least MIN_KNOWN.  When none is, the rule cannot be met by this
    detector's timing: the best objective among the candidates known most often is taken
    instead, and one line on stderr says so (the held-out table reports the fraction known).
    ValueError without candidates."""
    if not candidates:
        raise ValueError(f"{study}: no candidate model")
    pool = [c for c in candidates if c[0] >= MIN_KNOWN]
    if not pool:
        most = max(c[0] for c in candidates)
        pool = [c for c in candidates if c[0] == most]
        print(
            f"{study}: no horizon gives an estimate by contact + {KNOWN_BY_S:g} s in "
            f"{MIN_KNOWN:.0%} of validation trials; the best known is {most:.3f}: chosen among "
            "those horizons",
            file=sys.stderr,
        )
    return max(pool, key=lambda c: c[1])[2]


#: What the risk scripts read of a cached trial (:func:`paddysim.trial.cache.trial_record`).
RISK_RECORD_KEYS = (
    "imu",
    "t_contact_s",
    "stranded",
    "cleared",
    "perturbation",
    "ridge_scale",
    "run_up_m",
    "gt",
)


@dataclass(frozen=True)
class Job:
    """One trial to simulate."""

    split: str
    height_mm: float
    seed: int
    perturbed: bool


def trial_jobs(split: str) -> list[Job]:
    """The trials of a split ("train", "val" or "test"), each with its own seed."""
    if split == "train":
        heights, per = TRAIN_HEIGHTS_MM, TRAIN_PER_HEIGHT
    elif split == "val":
        heights, per = VAL_HEIGHTS_MM, VAL_PER_HEIGHT
    else:
        heights, per = TEST_HEIGHTS_MM, TEST_PER_HEIGHT
    jobs: list[Job] = []
    for perturbed in (False, True):
        seed = SEED_BASE[split] + (PERTURBED_OFFSET if perturbed else 0)
        for h in heights:
            n = per + (TEST_EXTRA_AT_50 if split == "test" and h == 50 else 0)
            for _ in range(n):
                jobs.append(Job(split, float(h), seed, perturbed))
                seed += 1
    return jobs


def trial_config(height_mm: float, perturbed: bool) -> TrialConfig:
    """The TrialConfig of one trial: the full schedule, the run-up drawn from
    ``RUN_UP_RANGE_M``, perturbed physics when ``perturbed``."""
    randomization = Randomization(perturb=perturbed, run_up_range=RUN_UP_RANGE_M)
    return TrialConfig(height_m=height_mm * 1e-3, randomization=randomization)


def detector_signature(profile: Any, method: str) -> str:
    """SHA-256 (16 hex) of the detector parameters the risk features are anchored on (a
    wheel-aware method's sections too; the IMU-only methods' signatures as before)."""
    parts = {
        "method": method,
        "model": asdict(profile.model),
        "use_gyro": profile.use_gyro,
        "features": asdict(profile.features),
        "logistic": asdict(profile.logistic),
        "cusum": asdict(profile.cusum),
    }
    if method in WHEEL_METHODS:
        for key in ("wheel_features", "wheel_logistic"):
            section = getattr(profile, key)
            parts[key] = None if section is None else asdict(section)
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cached(args: tuple[Job, TrialCache]) -> dict[str, Any]:
    """One trial from the cache, or simulated and stored (a worker's task)."""
    job, cache = args
    record = cache.trial(trial_config(job.height_mm, job.perturbed), job.seed, RISK_RECORD_KEYS)
    return {**record, "job": job}


def run_trials(
    jobs: list[Job], cache: str | Path | TrialCache, workers: int, desc: str
) -> list[dict[str, Any]]:
    """Every job's trial record (with its ``job``), from the cache or simulated, with
    progress; ``cache`` a directory (:func:`paddysim.trial.cache.open_cache`) or a cache."""
    if not isinstance(cache, TrialCache):
        cache = open_cache(cache, cache_fingerprints())
    items = [(j, cache) for j in jobs]
    if workers <= 1:
        return [_cached(a) for a in tqdm(items, desc=desc)]
    with ProcessPoolExecutor(workers) as ex:
        return list(tqdm(ex.map(_cached, items), total=len(items), desc=desc))


def verify_cache(trials: list[dict[str, Any]]) -> None:
    """Re-simulate the first trial and require byte-identical IMU data and outcome."""
    if not trials:
        return
    old = trials[0]
    job = old["job"]
    new = trial_record(run_trial(trial_config(job.height_mm, job.perturbed), job.seed))
    if not same_trial(old, new):
        raise SystemExit(
            f"cached trial {job} differs from a fresh simulation: the physics changed without "
            "changing its fingerprint (paddysim.trial.provenance); clear the cache"
        )


def detections(trial: dict[str, Any], method: str, profile: Any) -> tuple[Detection, ...]:
    """Online detections of ``method``; "truth" = the true contact + seeded jitter."""
    imu: ImuTrace = trial["imu"]
    if method == "truth":
        tc = trial["t_contact_s"]
        if tc is None:
            return ()
        rng = np.random.default_rng(trial["job"].seed)
        t = tc + float(rng.normal(0.0, TRUTH_JITTER_S))
        return (Detection(t_collision_s=t, t_decision_s=t, strength=1.0),)
    det = make_detector(method, profile=profile)
    return run_online(det.online(imu.dt), imu)


def matched(trial: dict[str, Any], dets: tuple[Detection, ...]) -> Detection | None:
    """The hit among ``dets`` (the scorer's rule and default window), or None."""
    hit, _ = match_detections(dets, trial["t_contact_s"], ScoringParams())
    return hit


def contact_offset(trials: list[dict[str, Any]], dets: list[Detection | None]) -> float:
    """Median of true minus detected contact time over the matched detections, s."""
    err = [t["t_contact_s"] - d.t_collision_s for t, d in zip(trials, dets, strict=True) if d]
    return float(np.median(err)) if err else 0.0


def flat_drive_calibration(trials: list[dict[str, Any]]) -> tuple[float, float, float]:
    """(effective rolling radius m, free-running effort N m, free-running wheel speed
    rad/s) over flat driving: from 1 s after motor start to 0.5 s before contact."""
    body, wheel, effort = [], [], []
    for t in trials:
        imu, tc = t["imu"], t["t_contact_s"]
        if imu.wheels is None or tc is None:
            continue
        on = np.flatnonzero(imu.motor > MOTOR_ON_LEVEL)
        sel = (imu.motor > MOTOR_ON_LEVEL) & (imu.t > imu.t[on[0]] + 1.0) & (imu.t < tc - 0.5)
        if np.count_nonzero(sel) < 10:
            continue
        gt = t["gt"]
        v = np.gradient(np.asarray(gt["pos"][:, 0], dtype=float), np.asarray(gt["t"], float))
        body.append(float(np.median(np.interp(imu.t[sel], gt["t"], v))))
        wheel.append(float(np.median(imu.wheels.velocity[sel].mean(axis=1))))
        effort.append(float(np.median(imu.wheels.effort[sel].mean(axis=1))))
    return (
        float(np.median(body) / np.median(wheel)),
        float(np.median(effort)),
        float(np.median(wheel)),
    )


@dataclass
class RiskRows:
    """Risk features of one split at one horizon (trials with a matched estimate).

    Attributes:
        X: features, (n, k), in the order of the names asked for.
        y: stranded, (n,).
        h: ridge height, mm, (n,).
        perturbed: perturbed physics, (n,).
        t_risk_after_contact: when the estimate was known, s after the true contact, (n,).
        n_trials: trials with contact in the split.
        index: trial index within the split, (n,).
        run_up: front of the robot to the ridge, m, (n,).
    """

    X: np.ndarray
    y: np.ndarray
    h: np.ndarray
    perturbed: np.ndarray
    t_risk_after_contact: np.ndarray
    n_trials: int
    index: np.ndarray
    run_up: np.ndarray


def risk_rows(
    trials: list[dict[str, Any]],
    dets: list[Detection | None],
    horizon_s: float,
    offset_s: float,
    names: tuple[str, ...],
) -> RiskRows:
    """The features ``names`` at each trial's matched detection (NaN rows dropped), with
    a neutral model carrying only the feature windows."""
    k = len(names)
    model = RiskModel(
        features=RiskFeatureParams(horizon_s=horizon_s, contact_offset_s=offset_s),
        names=names,
        mean=(0.0,) * k,
        scale=(1.0,) * k,
        coef=(0.0,) * k,
        intercept=0.0,
    )
    X, y, h, pert, lat, idx, run_up = [], [], [], [], [], [], []
    n_contact = 0
    for i, (tr, d) in enumerate(zip(trials, dets, strict=True)):
        if tr["t_contact_s"] is None:
            continue
        n_contact += 1
        if d is None:
            continue
        (est,) = risk_for_trace(tr["imu"], (d,), model)
        if est is None:
            continue
        v = np.array([est.features[n] for n in names])
        if not np.all(np.isfinite(v)):
            continue
        X.append(v)
        y.append(float(tr["stranded"]))
        h.append(tr["job"].height_mm)
        pert.append(tr["job"].perturbed)
        lat.append(est.t_risk_s - tr["t_contact_s"])
        idx.append(i)
        run_up.append(tr["run_up_m"])
    return RiskRows(
        np.array(X).reshape(-1, k),
        np.array(y),
        np.array(h),
        np.array(pert, dtype=bool),
        np.array(lat),
        n_contact,
        np.array(idx, dtype=int),
        np.array(run_up),
    )


def fit_risk_model(
    X: np.ndarray,
    y: np.ndarray,
    names: tuple[str, ...],
    horizon_s: float,
    offset_s: float,
    l2: float,
) -> RiskModel:
    """L2 logistic regression (:func:`detector.stats.fit_logistic`) on the standardised
    training features ``X`` (columns ``names``) against stranded ``y``."""
    mean = X.mean(axis=0)
    scale = X.std(axis=0)
    scale = np.where(scale > 0.0, scale, 1.0)
    w, w0 = fit_logistic((X - mean) / scale, y, l2=l2)
    return RiskModel(
        features=RiskFeatureParams(horizon_s=horizon_s, contact_offset_s=offset_s),
        names=names,
        mean=tuple(float(x) for x in mean),
        scale=tuple(float(x) for x in scale),
        coef=tuple(float(x) for x in w),
        intercept=w0,
    )


def risk_scores(
    y: np.ndarray, p: np.ndarray, h: np.ndarray, t_known_after_contact: np.ndarray
) -> dict[str, Any]:
    """AUC, Brier, AUC at 50 mm, how many estimates were known by contact + 1 s and the
    AUC of those (``auc_known_by_1s``), of
    outcomes ``y``, forecasts ``p``, heights ``h`` (mm) and when each was known (s after
    the true contact)."""
    at50 = h == 50.0
    known = t_known_after_contact <= KNOWN_BY_S + 1e-9
    return {
        "n_estimates": int(y.size),
        "stranded": int(y.sum()),
        "auc": roc_auc(y, p),
        "brier": brier(y, p),
        "auc_50mm": roc_auc(y[at50], p[at50]),
        "n_50mm": int(at50.sum()),
        "stranded_50mm": int(y[at50].sum()),
        "known_by_1s": int(np.count_nonzero(known)),
        "auc_known_by_1s": roc_auc(y[known], p[known]),
    }
