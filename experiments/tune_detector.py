"""Identify and tune the detector on simulated trials; write the "paddysim" profile.

1. Simulate training trials (seeds disjoint from every sweep's): no-obstacle trials for the
   model, and trials at the paper's heights for the rule's thresholds.
2. Identify the drive and pitch model (tau, b, c, alpha_z, omega_p, zeta_p) by maximum
   likelihood of the EKF innovations on the no-obstacle trials (``detector.identify``), with
   the gyro's pitch rate (the accelerometers alone confound a_x and pitch: docs/detector.md).
3. Grid-search the beta random-walk intensity q_beta and the rule's peak and drop thresholds
   on the training trials; the objective is detection rate - false-alarm-trial rate -
   0.5 x mean |timing error| (s); then re-centre ``decel_lag_s`` on the median timing error.
   The same for the baselines' thresholds.
4. Score the tuned profile on held-out trials (the paper preset with another sweep seed) and
   write ``src/detector/profiles/paddysim.json`` with the values and this provenance.

    python experiments/tune_detector.py [--workers 2] [--out src/detector/profiles/paddysim.json]
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import pickle
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from detector.baselines import AccelThresholdParams, BetaThresholdParams, CusumParams
from detector.detect import DecisionParams
from detector.fileio import atomic_path
from detector.identify import DEFAULT_FIT, identify
from detector.pipeline import detect
from detector.profiles import Profile, profile_to_dict, save_profile
from paddysim import __version__
from paddysim import ridge as ridge_module
from paddysim.params import TrialConfig
from paddysim.runner import run_trial
from paddysim.scene import MODELS_DIR
from paddysim.scoring import ScoringParams, aggregate, score_trial

IDENT_SEEDS = range(900_000, 900_004)  # no-obstacle trials for identification
TRAIN_HEIGHTS_MM = (0, 30, 40, 50, 55, 60)
TRAIN_SEEDS = range(910_000, 910_004)
HELDOUT_HEIGHTS_MM = (0, 30, 40, 50, 55, 60)
HELDOUT_SEEDS = range(920_000, 920_005)
WAVELETS = ("paul", "morlet", "mexhat")


CACHE = Path(__file__).resolve().parent / "results" / "tune_cache"


def _simulate(job: tuple[float, int]):
    """One trial (cached on disk, keyed by the full trial configuration and the seed)."""
    h_mm, seed = job
    config = TrialConfig(height_m=h_mm * 1e-3)
    models = sorted(MODELS_DIR.glob("*.xml"))  # the MJCF is part of the trial's definition
    key = hashlib.sha256(
        json.dumps([config.to_dict(), seed], sort_keys=True).encode()
        + b"".join(p.read_bytes() for p in models)
        + Path(ridge_module.__file__).read_bytes()
    ).hexdigest()
    path = CACHE / f"{key[:24]}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    r = run_trial(config, seed)
    out = (h_mm, seed, r.imu, r.summary.t_contact_s)
    CACHE.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(out))
    return out


def simulate(jobs, workers: int):
    with ProcessPoolExecutor(workers) as ex:
        return list(ex.map(_simulate, jobs))


def evaluate(trials, profile: Profile, method: str, wavelet: str, mode: str = "offline"):
    scores = []
    for h, seed, imu, t_c in trials:
        res = detect(imu, method=method, wavelet=wavelet, mode=mode, profile=profile)
        scores.append(score_trial(f"h{h:g}_s{seed}", h, t_c, res.detections, ScoringParams()))
    return aggregate(method, wavelet, mode, scores), scores


def objective(agg) -> float:
    err = agg.timing_error_mean_abs_s if agg.timing_error_mean_abs_s is not None else 3.0
    fa = agg.false_alarm_trials / max(agg.trials, 1)
    return (agg.detection_rate or 0.0) - fa - 0.5 * err


def recentre_lag(profile: Profile, wavelet: str, scores) -> Profile:
    errors = [s.timing_error_s for s in scores if s.hit]
    if not errors:
        return profile
    d = profile.decision_for(wavelet)
    d = replace(d, decel_lag_s=float(d.decel_lag_s + np.median(errors)))
    return replace(profile, decision={**profile.decision, wavelet: d})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("src/detector/profiles/paddysim.json"))
    args = ap.parse_args()
    t0 = time.perf_counter()

    ident = simulate([(0, s) for s in IDENT_SEEDS], args.workers)
    traces = [imu for *_, imu, _ in ident]
    noise = ("q_a", "q_z", "q_theta", "r_accel", "r_gyro")
    first = identify(traces, use_gyro=True, fit=noise)  # noise intensities at the defaults
    fit = identify(traces, use_gyro=True, initial=first.params, fit=DEFAULT_FIT + noise)
    model = fit.params
    print(
        f"identified on {len(ident)} no-obstacle trials: "
        + ", ".join(f"{k}={getattr(model, k):.4g}" for k in fit.fitted)
        + f" (NIS mean {fit.nis_mean:.2f}, success {fit.success})"
    )

    train = simulate([(h, s) for h in TRAIN_HEIGHTS_MM for s in TRAIN_SEEDS], args.workers)
    base = Profile(name="paddysim", model=model, use_gyro=True)

    # The filter's process noise: the identified q_a lets a_x follow every lobe impact and
    # leaves beta uninformative, so q_a (scaled down) and q_beta are tuned for detection.
    best_q, best_score = None, -np.inf
    grid = itertools.product((1.0, 1e-2, 1e-4), (1.0, 10.0, 100.0), (1.0, 0.25))
    for qa_scale, q_beta, r_scale in grid:
        trial_model = replace(
            model, q_a=model.q_a * qa_scale, q_beta=q_beta, r_accel=model.r_accel * r_scale
        )
        prof = replace(base, model=trial_model)
        agg, _ = evaluate(train, prof, "paper", "paul")
        print(
            f"  q_a x {qa_scale:g}, q_beta={q_beta:g}, r_accel x {r_scale:g}: paul default rule "
            f"-> {objective(agg):+.2f} (rate {agg.detection_rate}, FA {agg.false_alarm_trials})"
        )
        if objective(agg) > best_score:
            best_q, best_score = (qa_scale, q_beta, r_scale), objective(agg)
    decisions: dict[str, DecisionParams] = {}
    model = replace(
        model, q_a=model.q_a * best_q[0], q_beta=best_q[1], r_accel=model.r_accel * best_q[2]
    )
    profile = replace(base, model=model)
    for wavelet in WAVELETS:
        best, best_obj = profile.decision_for(wavelet), -np.inf
        for peak_db, drop_db in itertools.product((-24.0, -18.0, -12.0, -6.0), (2.0, 4.0, 6.0)):
            d = replace(
                DecisionParams.for_wavelet(wavelet), accel_peak_db=peak_db, beta_drop_db=drop_db
            )
            prof = replace(profile, decision={**profile.decision, wavelet: d})
            agg, scores = evaluate(train, prof, "paper", wavelet)
            prof = recentre_lag(prof, wavelet, scores)
            agg, _ = evaluate(train, prof, "paper", wavelet)
            if objective(agg) > best_obj:
                best, best_obj = prof.decision_for(wavelet), objective(agg)
        decisions[wavelet] = best
        print(
            f"  {wavelet}: peak {best.accel_peak_db:g} dB, drop {best.beta_drop_db:g} dB, "
            f"lag {best.decel_lag_s:.2f} s -> {best_obj:+.2f}"
        )
    profile = replace(profile, decision=decisions)

    # Baselines: one threshold each.
    grids = {
        "accel-threshold": (
            "accel_threshold",
            AccelThresholdParams(),
            "threshold_mps2",
            (0.1, 0.2, 0.3, 0.5, 0.8, 1.2),
        ),
        "beta-threshold": (
            "beta_threshold",
            BetaThresholdParams(),
            "threshold_per_s",
            (1.0, 2.0, 5.0, 10.0, 20.0, 40.0),
        ),
        "cusum": ("cusum", CusumParams(), "threshold", (5.0, 9.0, 15.0, 25.0, 40.0, 60.0)),
    }
    for method, (attr, default, name, values) in grids.items():
        best_v, best_obj = getattr(default, name), -np.inf
        for v in values:
            prof = replace(profile, **{attr: replace(default, **{name: v})})
            agg, _ = evaluate(train, prof, method, "paul")
            if objective(agg) > best_obj:
                best_v, best_obj = v, objective(agg)
        profile = replace(profile, **{attr: replace(default, **{name: best_v})})
        print(f"  {method}: {name} = {best_v:g} -> {best_obj:+.2f}")

    held = simulate([(h, s) for h in HELDOUT_HEIGHTS_MM for s in HELDOUT_SEEDS], args.workers)
    results = {}
    print(
        f"held-out: {len(held)} trials, heights {HELDOUT_HEIGHTS_MM} mm, "
        f"{len(HELDOUT_SEEDS)} seeds each"
    )
    print(
        f"{'method':>16} {'wavelet':>7} {'mode':>7} {'rate':>5} {'FA':>3} {'med err':>8} "
        f"{'|err|':>6} {'latency':>8}"
    )
    for method in ("paper", "beta-threshold", "accel-threshold", "cusum"):
        for wavelet in WAVELETS if method == "paper" else ("paul",):
            for mode in ("offline", "online"):
                agg, _ = evaluate(held, profile, method, wavelet, mode)
                results[f"{method}/{wavelet}/{mode}"] = agg.to_dict()
                f = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
                print(
                    f"{method:>16} {wavelet:>7} {mode:>7} {f(agg.detection_rate):>5} "
                    f"{agg.false_alarm_trials:>3} {f(agg.timing_error_median_s):>8} "
                    f"{f(agg.timing_error_mean_abs_s):>6} {f(agg.latency_median_s):>8}"
                )
    profile = replace(
        profile,
        provenance={
            "method": "experiments/tune_detector.py",
            "paddysim_version": __version__,
            "identification": {
                "seeds": list(IDENT_SEEDS),
                "height_mm": 0,
                "fitted": list(fit.fitted),
                "nis_mean": fit.nis_mean,
                "use_gyro": True,
            },
            "training": {"heights_mm": list(TRAIN_HEIGHTS_MM), "seeds": list(TRAIN_SEEDS)},
            "held_out": {
                "heights_mm": list(HELDOUT_HEIGHTS_MM),
                "seeds": list(HELDOUT_SEEDS),
                "scores": results,
            },
            "objective": "detection rate - false-alarm-trial rate - 0.5 * mean |timing error| (s)",
        },
    )
    save_profile(profile, args.out)
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")
    assert profile_to_dict(profile)["name"] == "paddysim"


if __name__ == "__main__":
    main()
