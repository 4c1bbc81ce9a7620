"""Identify and tune the detector on simulated trials; write the "paddysim" profile and the
held-out tables of docs/detector.md.

Seeds (disjoint, docs/detector.md "Tuning protocol"): training 10000-19999 (identification,
every fitted or tuned value), validation 20000-29999 (choices between tuned candidates: the
fast classifier's regularisation and alarm logic), test 30000-39999 (the held-out tables,
looked at once).  Half of the training, validation and test trials use perturbed physics
(``Randomization(perturb=True)``) when the simulator offers it.

1. Identify the drive and pitch model by maximum likelihood of the EKF innovations on
   no-obstacle training trials (``detector.identify``), with the gyro's pitch rate.
2. Tune that gyro-aided filter's process noise for the paper's rule, then per mother wavelet
   the rule's peak and drop thresholds and its timing refinement (training trials): method
   ``paper-gyro`` (:func:`tune_filter`, :func:`tune_rule`).
2b. The paper's own two-accelerometer filter (method ``paper``, :func:`tune_paper_filter`):
   its noise by the paper's Fig. 7(a) criterion on the 0 mm training trials
   (:func:`choose_paper_noise`), then its rule per wavelet tuned on training trials, with
   q_beta chosen on validation trials (:func:`tune_paper_rule`).
3. One threshold per baseline; the clock's delay: the median contact delay after motor
   start (training trials).
4. Fit the logistic classifier (``detector.logistic``) on training trials; choose its L2
   weight, alarm threshold, confirmation count and re-arm time on validation trials.
5. Score every method on the test trials, nominal and perturbed, per height; write the
   profile (with the physics fingerprint) and the tables into docs/detector.md.

    python experiments/tune_detector.py [--workers 1] [--cache DIR] [--out PROFILE] [--docs MD]

``--paper-levers`` (issue 20) runs only the paper rule's two levers on the cached training
and validation trials (:func:`tune_paper_levers`: the guard that follows the cone of
influence, per-event thresholds), rewrites only the profile's ``paper_filter`` section and
scores the choice once on the fresh test block ``test_paper_levers`` (src/paddysim/seeds.py).
"""

from __future__ import annotations

import argparse
import itertools
import math
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks
from tqdm import tqdm

from detector.band_power import band_powers
from detector.baselines import (
    AccelThresholdParams,
    BetaThresholdParams,
    ClockParams,
    CusumParams,
    motor_start_s,
)
from detector.decision import TIMING_FEATURES, DecisionParams, Detection
from detector.features import WindowFeatures, feature_names
from detector.fileio import atomic_path
from detector.identify import DEFAULT_FIT, identify
from detector.logistic import AlarmLogic, LogisticParams, fit_standardised_logistic, probability
from detector.model import ModelParams
from detector.paper_filter import PaperFilter
from detector.paper_rule import apply_rule, collision_time, run_filter
from detector.pipeline import METHODS, RULE_METHODS, detect
from detector.profiles import Profile, load_profile, profile_to_dict, save_profile
from detector.trace import ImuTrace
from detector.wavelets import DEFAULT_WAVELET, WAVELET_NAMES
from paddysim import __version__
from paddysim.engine import profile_record
from paddysim.evaluation.metrics import MethodScore, ScoringParams, aggregate, score_trial
from paddysim.evaluation.tuning import (
    IDENT_SPECS,
    SEED_RANGES,
    Trial,
    TrialSpec,
    choose_paper_noise,
    lever_test_specs,
    plan_sets,
    simulate,
)
from paddysim.physics.params import RUN_UP_RANGE_M
from paddysim.physics.runup import RUN_UP_BANDS_M, run_up_band
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import (
    TracesChanged,
    physics_fingerprint,
    refingerprint,
    trace_digest,
)

ROOT = Path(__file__).resolve().parents[1]
DOCS_BEGIN = "<!-- tune_detector: held-out tables (generated) -->"
DOCS_END = "<!-- tune_detector: end -->"


# -- trials -------------------------------------------------------------------------------


# -- scoring ------------------------------------------------------------------------------


def score(
    trials: Sequence[Trial],
    dets: Sequence[Sequence[Detection]],
    method: str,
    wavelet: str,
    mode: str,
) -> MethodScore:
    """Aggregate scores (the scorer's default hit window) of detections per trial."""
    params = ScoringParams()
    scores = [
        score_trial(
            tr.spec.label, tr.spec.height_mm, tr.t_contact_s, d, params, motor_on_s=tr.motor_on_s
        )
        for tr, d in zip(trials, dets, strict=True)
    ]
    return aggregate(method, wavelet, mode, scores)


#: (method, trial label) pairs whose detector raised (a diverged EKF: non-finite estimates)
FAILURES: list[tuple[str, str]] = []


def run_method(trials: Sequence[Trial], profile: Profile, method: str, wavelet: str, mode: str):
    """Detections of ``method`` on every trial (none where the detector fails: the trial
    is recorded in :data:`FAILURES` and scored as a miss)."""
    out = []
    for tr in trials:
        try:
            dets = detect(tr.imu, method=method, wavelet=wavelet, mode=mode, profile=profile)
            out.append(dets.detections)
        except ValueError:
            FAILURES.append((f"{method}/{wavelet}/{mode}", tr.spec.label))
            out.append(())
    return out


def objective(agg: MethodScore) -> float:
    """Detection rate - false alarms per trial - 0.5 x mean |timing error| (s)."""
    err = agg.timing_error_mean_abs_s if agg.timing_error_mean_abs_s is not None else 1.0
    return (agg.detection_rate or 0.0) - (agg.false_alarms_per_trial or 0.0) - 0.5 * err


# -- paper's rule -------------------------------------------------------------------------


def identify_model(trials: Sequence[Trial], cache: Path):
    """Noise intensities at the default dynamics, then dynamics and noise together (cached
    under the physics fingerprint)."""
    path = cache / f"identification_{physics_fingerprint()}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    fit = _identify([tr.imu for tr in trials])
    with atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(fit))
    return fit


def _identify(traces: list[ImuTrace]):
    noise = ("q_a", "q_z", "q_theta", "r_accel", "r_gyro")
    first = identify(traces, use_gyro=True, fit=noise)
    return identify(traces, use_gyro=True, initial=first.params, fit=DEFAULT_FIT + noise)


def tune_filter(base: Profile, train: Sequence[Trial]) -> Profile:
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


def _rule_detections(cache, d: DecisionParams) -> list[list[Detection]]:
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


def tune_rule(profile: Profile, train: Sequence[Trial], wavelet: str) -> DecisionParams:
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
    train: Sequence[Trial],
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
        d = _recentre(cache, d)
        agg = score(train, _rule_detections(cache, d), "paper", wavelet, "offline")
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


def _recentre(cache, d: DecisionParams) -> DecisionParams:
    """Shift ``decel_lag_s`` by the median timing error of the near hits (within 1.5 s)."""
    errors = []
    for (tr, _, _), dets in zip(cache, _rule_detections(cache, d), strict=True):
        if tr.t_contact_s is None or not dets:
            continue
        e = min((x.t_collision_s - tr.t_contact_s for x in dets), key=abs)
        if abs(e) <= 1.5:
            errors.append(e)
    return replace(d, decel_lag_s=float(d.decel_lag_s + np.median(errors))) if errors else d


# -- the paper's two-accelerometer filter (method "paper", issue 20) ---------------------

#: Collision-force random-walk intensities q_beta (1/s^3) tried with the rule's tuning.
PAPER_Q_BETA_GRID = (1.0, 10.0, 100.0)


def paper_rule_candidates(
    model: ModelParams, train: Sequence[Trial], wavelet: str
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
    model: ModelParams, decision: DecisionParams, trials: Sequence[Trial], wavelet: str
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
    train: Sequence[Trial],
    wavelet: str,
    val: Sequence[Trial] | None = None,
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
    train: Sequence[Trial], val: Sequence[Trial] | None = None, base: ModelParams | None = None
) -> PaperFilter:
    """The paper's filter (method ``paper``): its noise by the Fig. 7(a) criterion on the
    0 mm training trials (:func:`choose_paper_noise`), then q_beta and the Paul rule
    (:func:`tune_paper_rule`: tuned on training, q_beta chosen on the validation trials
    ``val``; Paul is the paper's wavelet), then the other wavelets' rules on training."""
    zero = [tr for tr in train if tr.spec.height_mm == 0]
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


# -- issue 20: the two levers on the paper's rule (guard and per-event thresholds) -------

#: Lever A: multiples of the wavelet's e-folding time the "coi" guard keeps off an edge.
LEVER_COI_MARGINS = (0.25, 0.5, 0.75, 1.0, 1.5)
#: Lever B: the motor-edge windows (s) with their own thresholds, the fixed guards (s)
#: tried with them, and the edge windows' beta-drop grid (dB; the motor edges change beta
#: by 13-21 dB, the collision by about 6 dB: docs/replicate/report.md, Table 3).
LEVER_EDGE_WINDOWS_S = (4.0, 5.0, 6.0)
LEVER_GUARDS_S = (1.0, 2.0, 3.0)
LEVER_EDGE_DROP_DB = (2.0, 4.0, 6.0, 9.0, 12.0)


def lever_cache(model: ModelParams, trials: Sequence[Trial], d: DecisionParams, wavelet: str):
    """(trial, estimates, band powers) of the paper filter ``model`` on each trial, the
    powers computed for ``d``'s guard (the "coi" guard's power depends on the motor edges
    and ``coi_margin``)."""
    out = []
    for tr in trials:
        est = run_filter(tr.imu, model, use_gyro=False)
        powers = band_powers(
            est.a_x, est.beta, tr.imu.dt, wavelet=wavelet, decision=d, u=tr.imu.motor
        )
        out.append((tr, est, powers))
    return out


def _search(cache, start: DecisionParams, grids: Sequence[Sequence[dict]], lobe_s: float):
    """Coordinate search of the rule on precomputed ``cache``: each grid a list of field
    overrides tried on the best so far (``_recentre`` on the lag); returns (best, obj)."""
    best, best_obj = start, -math.inf

    def consider(d: DecisionParams) -> None:
        nonlocal best, best_obj
        d = _recentre(cache, d)
        obj = objective(
            score(
                [c[0] for c in cache],
                _rule_detections(cache, d),
                "paper",
                DEFAULT_WAVELET,
                "offline",
            )
        )
        if obj > best_obj:
            best, best_obj = d, obj

    consider(start)
    for grid in grids:
        base = best
        for over in grid:
            consider(replace(base, **over))
    return best, best_obj


def _threshold_grid() -> list[dict]:
    return [
        {"accel_peak_db": p, "beta_drop_db": q}
        for p, q in itertools.product(RULE_PEAK_DB, RULE_DROP_DB)
    ]


def _timing_grid(lobe_s: float) -> list[dict]:
    return [
        {"timing": tm, "smooth_s": float(sm), "onset_search_s": se}
        for tm, sm, se in itertools.product(
            TIMING_FEATURES, (0.5, 0.75, lobe_s, 1.0), RULE_SEARCH_WINDOWS_S
        )
    ]


def _edge_grid(guards_s: Sequence[float]) -> list[dict]:
    return [
        {"guard_s": g, "edge_window_s": w, "edge_peak_db": p, "edge_drop_db": q}
        for g, w, p, q in itertools.product(
            guards_s, LEVER_EDGE_WINDOWS_S, RULE_PEAK_DB, LEVER_EDGE_DROP_DB
        )
    ]


def lever_scores(
    model: ModelParams, d: DecisionParams, trials: Sequence[Trial], wavelet: str = DEFAULT_WAVELET
) -> dict:
    """Offline scores of the paper's rule ``d`` on ``trials``: objective, detection rate,
    FA/trial, median |error| (s)."""
    cache = lever_cache(model, trials, d, wavelet)
    agg = score(trials, _rule_detections(cache, d), "paper", wavelet, "offline")
    return {
        "objective": objective(agg),
        "detection_rate": agg.detection_rate,
        "false_alarms_per_trial": agg.false_alarms_per_trial,
        "abs_error_median_s": agg.abs_error_median_s,
    }


def tune_paper_levers(
    pf: PaperFilter, train: Sequence[Trial], val: Sequence[Trial]
) -> tuple[DecisionParams, dict]:
    """Issue 20's two levers on the paper's rule (Paul), tuned on ``train``, chosen on
    ``val`` by :func:`objective` against the current rule:

    * A: the "coi" guard (``DecisionParams.guard``) per margin of
      :data:`LEVER_COI_MARGINS`, thresholds, timing and thresholds again;
    * B: the fixed guard with per-event thresholds (motor-edge windows of
      :data:`LEVER_EDGE_WINDOWS_S`, guards of :data:`LEVER_GUARDS_S`), then the free
      thresholds and timing;
    * A+B: the best A with per-event thresholds, then the free thresholds.

    Returns the chosen rule (the current one when no lever beats it on validation) and a
    record of every candidate's training and validation scores."""
    model = pf.model
    cur = pf.decision_for(DEFAULT_WAVELET)
    lobe_s = 2.0 * np.pi / model.omega_p
    thr, tim = _threshold_grid(), _timing_grid(lobe_s)
    cands: dict[str, tuple[DecisionParams, float]] = {}
    fixed = lever_cache(model, train, cur, DEFAULT_WAVELET)
    cands["current"] = (cur, _search(fixed, cur, [], lobe_s)[1])
    best_a: tuple[DecisionParams, float] | None = None
    coi_caches = {}
    for m in LEVER_COI_MARGINS:
        start = replace(cur, guard="coi", coi_margin=m)
        coi_caches[m] = lever_cache(model, train, start, DEFAULT_WAVELET)
        d, obj = _search(coi_caches[m], start, [thr, tim, thr], lobe_s)
        print(f"  lever A, margin {m:g}: training {obj:+.3f}")
        if best_a is None or obj > best_a[1]:
            best_a = (d, obj)
    assert best_a is not None
    cands["A: coi guard"] = best_a
    # B on the fixed guard (the shipped rule when this was first run; explicit for re-runs)
    fixed_cur = replace(cur, guard="fixed")
    fixed_b = (
        fixed if cur.guard == "fixed" else lever_cache(model, train, fixed_cur, DEFAULT_WAVELET)
    )
    d_b, obj_b = _search(fixed_b, fixed_cur, [_edge_grid(LEVER_GUARDS_S), thr, tim, thr], lobe_s)
    cands["B: per-event thresholds"] = (d_b, obj_b)
    print(f"  lever B: training {obj_b:+.3f}")
    a = best_a[0]
    d_ab, obj_ab = _search(
        coi_caches[a.coi_margin], a, [_edge_grid((a.guard_s,)), thr, tim], lobe_s
    )
    cands["A+B"] = (d_ab, obj_ab)
    print(f"  lever A+B: training {obj_ab:+.3f}")
    record: dict = {"candidates": {}}
    for name, (d, _obj) in cands.items():
        v = lever_scores(model, d, val)
        tr = lever_scores(model, d, train)
        record["candidates"][name] = {
            "training": tr,
            "validation": v,
            "rule": {k: getattr(d, k) for k in (
                "guard", "guard_s", "coi_margin", "edge_window_s", "edge_peak_db",
                "edge_drop_db", "accel_peak_db", "beta_drop_db", "timing", "smooth_s",
                "onset_search_s", "decel_lag_s")},
        }  # fmt: skip
        print(
            f"  {name}: training {tr['objective']:+.3f}, validation {v['objective']:+.3f} "
            f"(rate {v['detection_rate']:.2f}, FA {v['false_alarms_per_trial']:.2f}, "
            f"median |err| {_f(v['abs_error_median_s'])} s)"
        )
    chosen = max(
        cands, key=lambda k: (record["candidates"][k]["validation"]["objective"], k == "current")
    )
    record["chosen"] = chosen
    record["chosen_on"] = "validation (objective: rate - FA/trial - 0.5 mean |error|)"
    record["training_trials"], record["validation_trials"] = len(train), len(val)
    return cands[chosen][0], record


def tune_baselines(profile: Profile, train: Sequence[Trial]) -> Profile:
    """One threshold per baseline (training trials)."""
    grids = {
        "accel-threshold": ("accel_threshold", "threshold_mps2", (0.1, 0.2, 0.3, 0.5, 0.8, 1.2)),
        "beta-threshold": ("beta_threshold", "threshold_per_s", (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)),
        "cusum": ("cusum", "threshold", (5.0, 9.0, 15.0, 25.0, 40.0, 60.0)),
    }
    defaults = {
        "accel_threshold": AccelThresholdParams(),
        "beta_threshold": BetaThresholdParams(),
        "cusum": CusumParams(),
    }
    for method, (attr, name, values) in grids.items():
        best_v, best_obj = getattr(defaults[attr], name), -np.inf
        for v in values:
            prof = replace(profile, **{attr: replace(defaults[attr], **{name: v})})
            agg = score(
                train,
                run_method(train, prof, method, DEFAULT_WAVELET, "online"),
                method,
                DEFAULT_WAVELET,
                "online",
            )
            if objective(agg) > best_obj:
                best_v, best_obj = v, objective(agg)
        profile = replace(profile, **{attr: replace(defaults[attr], **{name: best_v})})
        print(f"  {method}: {name} = {best_v:g} -> {best_obj:+.2f}")
    return profile


def tune_clock(profile: Profile, train: Sequence[Trial]) -> Profile:
    """The clock's delay: the median of (contact - motor start), s, over the training trials
    with contact (motor start: the first sample of the trace with the motor on)."""
    delays, seeds = [], []
    for tr in train:
        t_on = motor_start_s(tr.imu.t, tr.imu.motor)
        if tr.t_contact_s is not None and t_on is not None:
            delays.append(tr.t_contact_s - t_on)
            seeds.append(tr.spec.seed)
    if not delays:
        raise SystemExit("no training trial has a contact: the clock's delay is undefined")
    delay = round(float(np.median(delays)), 3)
    runs = _seed_runs(sorted(seeds))
    note = (
        f"median contact delay after motor start of {len(delays)} training trials with "
        f"contact, seeds {runs} (experiments/tune_detector.py tune_clock)"
    )
    print(f"  clock: delay {delay:.3f} s ({note})")
    return replace(profile, clock=ClockParams(delay_s=delay, provenance=note))


def _seed_runs(seeds: Sequence[int]) -> str:
    """Sorted seeds as runs of consecutive ones: "11006-11035, 16006-16035"."""
    runs: list[list[int]] = []
    for s in seeds:
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    return ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in runs)


# -- the fast classifier ------------------------------------------------------------------

POSITIVE_S = (0.15, 1.0)  # s after contact: samples labelled "contact within the last second"
NEGATIVE_BEFORE_S = 0.25  # s, samples this long before contact (and no-contact trials): 0


def trial_features(trials: Sequence[Trial], profile: Profile) -> list[np.ndarray]:
    """Causal features per sample, (N, d) per trial (NaN rows where there are none)."""
    out = []
    names = feature_names(profile.features)
    for tr in trials:
        wf = WindowFeatures(tr.imu.dt, profile.features)
        F = np.full((tr.imu.n, len(names)), np.nan)
        for k in range(tr.imu.n):
            f = wf.push(tr.imu.accel[k], tr.imu.gyro[k], float(tr.imu.motor[k]))
            if f is not None:
                F[k] = f
        out.append(F)
    return out


def sample_labels(tr: Trial, F: np.ndarray) -> np.ndarray:
    """1 in [t_c + POSITIVE_S], 0 before t_c - NEGATIVE_BEFORE_S or without contact, -1 else."""
    t = tr.imu.t
    ok = ~np.isnan(F[:, 0])
    y = np.full(t.size, -1)
    if tr.t_contact_s is None:
        y[ok] = 0
        return y
    y[ok & (t < tr.t_contact_s - NEGATIVE_BEFORE_S)] = 0
    y[ok & (t >= tr.t_contact_s + POSITIVE_S[0]) & (t <= tr.t_contact_s + POSITIVE_S[1])] = 1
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


def target_objective(agg: MethodScore) -> float:
    """Issue 8's targets as one number: rate - 3 x FA/trial - latency excess over 0.5 s
    (median) and 1.0 s (p95) - 0.05 x median latency (s; prefers the faster of equals)."""
    med = agg.latency_median_s if agg.latency_median_s is not None else 2.0
    p95 = agg.latency_p95_s if agg.latency_p95_s is not None else 2.0
    return (
        (agg.detection_rate or 0.0)
        - 3.0 * (agg.false_alarms_per_trial or 0.0)
        - max(0.0, med - 0.5)
        - max(0.0, p95 - 1.0)
        - 0.05 * med
    )


def tune_logistic(
    profile: Profile, train: Sequence[Trial], val: Sequence[Trial]
) -> tuple[LogisticParams, dict]:
    """Fit on training trials; choose L2 and the alarm logic on validation trials."""
    names = feature_names(profile.features)
    Ftr, Fva = trial_features(train, profile), trial_features(val, profile)
    X = np.vstack(Ftr)
    Y = np.concatenate([sample_labels(tr, F) for tr, F in zip(train, Ftr, strict=True)])
    keep = Y >= 0
    best, best_obj, record = None, -np.inf, {}
    for l2 in (1e-4, 1e-3, 1e-2):
        mean, std, w, b = fit_standardised_logistic(X[keep], Y[keep], l2=l2)
        base = LogisticParams(
            feature_names=names,
            mean=tuple(mean.tolist()),
            std=tuple(std.tolist()),
            weights=tuple(w.tolist()),
            bias=b,
        )
        for p_on, n_confirm, rearm in itertools.product(
            (0.3, 0.4, 0.5, 0.6, 0.7), (1, 2, 3, 5), (3.0, 6.0, 12.0)
        ):
            prm = replace(base, p_on=p_on, n_confirm=n_confirm, p_off=min(0.2, p_on), rearm_s=rearm)
            prm = replace(prm, lag_s=choose_lag(train, Ftr, prm))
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
        training_samples=int(keep.sum()),
        positive_samples=int((Y == 1).sum()),
        label_window_s=list(POSITIVE_S),
        negative_before_s=NEGATIVE_BEFORE_S,
    )
    return best, record


# -- held-out tables ----------------------------------------------------------------------

#: (method, wavelet, mode) rows of the held-out tables.
TABLE_ROWS = (
    [("paper", DEFAULT_WAVELET, "offline"), ("paper-gyro", DEFAULT_WAVELET, "offline")]
    + [("paper", w, "online") for w in WAVELET_NAMES]
    + [(m, DEFAULT_WAVELET, "online") for m in METHODS if m != "paper"]
)


#: Per run-up band scores of the last :func:`held_out` (key + "/" + band).
BAND_RESULTS: dict[str, MethodScore] = {}


def held_out(
    profile: Profile, test: Sequence[Trial], rows: Sequence[tuple[str, str, str]] = TABLE_ROWS
) -> dict[str, MethodScore]:
    """Every table row (``rows``: method, wavelet, mode) on the nominal and the perturbed
    test trials (per run-up band in :data:`BAND_RESULTS`)."""
    results: dict[str, MethodScore] = {}
    BAND_RESULTS.clear()
    groups = {
        "nominal": [t for t in test if not t.spec.perturbed],
        "perturbed": [t for t in test if t.spec.perturbed],
    }
    for (method, wavelet, mode), (cond, trials) in tqdm(
        list(itertools.product(rows, groups.items())), desc="held-out", unit="row"
    ):
        if trials:
            dets = run_method(trials, profile, method, wavelet, mode)
            key = f"{method}/{wavelet}/{mode}/{cond}"
            results[key] = score(trials, dets, method, wavelet, mode)
            for band in RUN_UP_BANDS_M:
                sel = [k for k, t in enumerate(trials) if run_up_band(t.run_up_m) == band]
                if sel:
                    BAND_RESULTS[f"{key}/{band}"] = score(
                        [trials[k] for k in sel], [dets[k] for k in sel], method, wavelet, mode
                    )
    return results


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


def tables_markdown(
    results: dict[str, MethodScore],
    test: Sequence[Trial],
    markers: tuple[str, str] = (DOCS_BEGIN, DOCS_END),
) -> str:
    """The held-out tables (overall, then detection rate and median latency per height),
    between the docs ``markers`` (begin, end)."""
    n_nom = sum(not t.spec.perturbed for t in test)
    lines = [
        markers[0],
        "",
        f"Test seeds {min(t.spec.seed for t in test)}-{max(t.spec.seed for t in test)} "
        f"({len(test)} trials, {n_nom} nominal, {len(test) - n_nom} perturbed; run-ups drawn "
        f"in {RUN_UP_RANGE_M[0]:.2f}-{RUN_UP_RANGE_M[1]:.2f} m); hit = estimate within "
        "[-0.25, +1.0] s of contact; latency = decision time - contact time of the hits "
        "(offline: the end of the trace).",
        "",
        "Margins over the clock (`clock`: one alarm at motor start + the training trials' "
        "median contact delay, sensing nothing) are on the same trials: a method is worth "
        "its margin.",
        "",
        "| method | wavelet | mode | physics | trials | detection rate | FA / trial "
        "| median \\|error\\| | latency median | latency p95 | rate - clock | FA - clock |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, s in results.items():
        method, wavelet, mode, cond = key.split("/")
        clock = results.get(f"clock/paul/online/{cond}")
        d_rate = d_fa = None
        if clock is not None and s.detection_rate is not None and clock.detection_rate is not None:
            d_rate = s.detection_rate - clock.detection_rate
        if clock is not None and s.false_alarms_per_trial is not None:
            d_fa = s.false_alarms_per_trial - (clock.false_alarms_per_trial or 0.0)
        lines.append(
            f"| {method} | {wavelet if method in RULE_METHODS else '-'} | {mode} | {cond} "
            f"| {s.n_trials} | {_f(s.detection_rate)} | {_f(s.false_alarms_per_trial)} "
            f"| {_f(s.abs_error_median_s)} s | {_f(s.latency_median_s)} s "
            f"| {_f(s.latency_p95_s)} s | {_f(d_rate, '+.2f')} | {_f(d_fa, '+.2f')} |"
        )
    heights = sorted({t.spec.height_mm for t in test if t.spec.height_mm > 0})
    lines += [
        "",
        "Per height: detection rate / median latency (s); 0 mm: false alarms per trial.",
        "",
    ]
    lines.append(
        "| method | mode | physics | 0 mm FA | " + " | ".join(f"{h:g} mm" for h in heights) + " |"
    )
    lines.append("|---|---|---|---|" + "---|" * len(heights))
    for key, s in results.items():
        method, wavelet, mode, cond = key.split("/")
        zero = s.heights.get(0.0)
        cells = []
        for h in heights:
            hs = s.heights.get(float(h))
            cells.append(
                "-" if hs is None else f"{_f(hs.detection_rate)} / {_f(hs.latency_median_s, '.1f')}"
            )
        name = f"{method}/{wavelet}" if method in RULE_METHODS else method
        lines.append(
            f"| {name} | {mode} | {cond} | {_f(zero.false_alarms_per_trial) if zero else '-'} | "
            + " | ".join(cells)
            + " |"
        )
    lines += run_up_band_lines(results, test)
    if FAILURES:
        lines += ["", "Detector failures on test trials (diverged EKF, scored as misses): "]
        lines += [f"{m} on {t}" for m, t in sorted(set(FAILURES))]
    lines += ["", markers[1]]
    return "\n".join(lines)


def run_up_band_lines(results: dict[str, MethodScore], test: Sequence[Trial]) -> list[str]:
    """The per run-up band table: detection rate, FA / trial and median latency (s)."""
    counts = {b: sum(run_up_band(t.run_up_m) == b for t in test) for b in RUN_UP_BANDS_M}
    head = " | ".join(
        f"{b} {lo:.2f}-{hi:.2f} m ({counts[b]})" for b, (lo, hi) in RUN_UP_BANDS_M.items()
    )
    lines = [
        "",
        "Per run-up band (front of the robot to the ridge, trials in the band): detection rate "
        "/ FA per trial / median latency (s).",
        "",
        f"| method | mode | physics | {head} |",
        "|---|---|---|" + "---|" * len(RUN_UP_BANDS_M),
    ]
    for key in results:
        method, wavelet, mode, cond = key.split("/")
        cells = []
        for b in RUN_UP_BANDS_M:
            bs = BAND_RESULTS.get(f"{key}/{b}")
            cells.append(
                "-"
                if bs is None
                else f"{_f(bs.detection_rate)} / {_f(bs.false_alarms_per_trial)} / "
                f"{_f(bs.latency_median_s, '.2f')}"
            )
        name = f"{method}/{wavelet}" if method in RULE_METHODS else method
        lines.append(f"| {name} | {mode} | {cond} | " + " | ".join(cells) + " |")
    return lines


def _nearest_band_peak(tr: Trial, profile: Profile) -> tuple[float, float]:
    """Offset (s) of the 2-8 s a_x band-power peak nearest to contact, and its height (dB),
    whatever the rule's thresholds (why the rule's timing cannot be better than this)."""
    d = profile.paper_filter.decision_for(DEFAULT_WAVELET)
    try:
        est = run_filter(tr.imu, profile.paper_filter.model, use_gyro=False)
        db = band_powers(
            est.a_x, est.beta, tr.imu.dt, wavelet=DEFAULT_WAVELET, decision=d, u=tr.imu.motor
        ).rule_db
    except ValueError:  # a diverged filter
        return math.nan, math.nan
    peaks, _ = find_peaks(db)
    if peaks.size == 0:
        return math.nan, math.nan
    k = peaks[np.argmin(np.abs(tr.imu.t[peaks] - tr.t_contact_s))]
    return float(tr.imu.t[k] - tr.t_contact_s), float(db[k])


def offline_timing_markdown(profile: Profile, test: Sequence[Trial]) -> str:
    """Issue 8 item 4: the paper's offline collision time against contact, per height.

    Per trial with contact the detection nearest to contact within +-2 s (``found``);
    error = estimate - contact time.  Beside it, where the 2-8 s band peak nearest to
    contact lies (median and 10-90 % range) and how high it is, against the threshold."""
    thr = profile.paper_filter.decision_for(DEFAULT_WAVELET).accel_peak_db
    lines = [
        "",
        "The paper's rule offline (Paul), timing per height on the same test trials: found = a "
        "detection within +-2 s of contact; error = estimate - contact; band peak = the 2-8 s "
        f"a_x band-power peak nearest to contact (offset median [10 %, 90 %], height median; "
        f"the rule's threshold is {thr:g} dB).",
        "",
        "| height | physics | found | median error | max \\|error\\| | within 0.25 s "
        "| band peak offset | band peak height |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for perturbed in (False, True):
        trials = [t for t in test if t.spec.perturbed == perturbed and t.t_contact_s is not None]
        dets = run_method(trials, profile, "paper", DEFAULT_WAVELET, "offline")
        for h in sorted({t.spec.height_mm for t in trials}):
            errs, peaks = [], []
            for tr, d in zip(trials, dets, strict=True):
                if tr.spec.height_mm != h:
                    continue
                peaks.append(_nearest_band_peak(tr, profile))
                near = [x.t_collision_s - tr.t_contact_s for x in d]
                near = [e for e in near if abs(e) <= 2.0]
                if near:
                    errs.append(min(near, key=abs))
            e, pk = np.array(errs), np.array(peaks)
            off = pk[:, 0][np.isfinite(pk[:, 0])]
            lines.append(
                f"| {h:g} mm | {'perturbed' if perturbed else 'nominal'} | {len(errs)}/{len(pk)} | "
                f"{_f(float(np.median(e)) if e.size else None)} s | "
                f"{_f(float(np.max(np.abs(e))) if e.size else None)} s | "
                f"{int(np.sum(np.abs(e) <= 0.25))}/{len(pk)} | "
                f"{_f(float(np.median(off)) if off.size else None, '+.2f')} "
                f"[{_f(float(np.percentile(off, 10)) if off.size else None, '+.1f')}, "
                f"{_f(float(np.percentile(off, 90)) if off.size else None, '+.1f')}] s | "
                f"{_f(float(np.nanmedian(pk[:, 1])) if off.size else None, '.1f')} dB |"
            )
    return "\n".join(lines)


FIGURE = ROOT / "docs" / "img" / "detector_heldout.png"
FIGURE_ROWS = (
    "logistic/paul/online",
    "cusum/paul/online",
    "paper/paul/online",
    "paper/paul/offline",
    "paper-gyro/paul/offline",
)


def plot_held_out(scores: dict[str, dict], path: Path) -> Path:
    """Detection rate and median latency per height of the main rows, nominal and
    perturbed (from the profile's held-out scores, ``MethodScore.to_dict()`` form)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    width = 0.8 / len(FIGURE_ROWS)
    for col, cond in enumerate(("nominal", "perturbed")):
        for i, row in enumerate(FIGURE_ROWS):
            sc = scores.get(f"{row}/{cond}")
            if sc is None:
                continue
            hs = sorted((float(h), v) for h, v in sc["heights"].items() if float(h) > 0)
            x = np.arange(len(hs)) + (i - (len(FIGURE_ROWS) - 1) / 2) * width
            rate = [v["detection_rate"] or 0.0 for _, v in hs]
            lat = [
                np.nan if v["latency_median_s"] is None else v["latency_median_s"] for _, v in hs
            ]
            method, _, mode = row.split("/")
            label = f"{method} {mode}"
            axes[0, col].bar(x, rate, width, label=label)
            axes[1, col].bar(x, lat, width, label=label)
            axes[1, col].set_xticks(np.arange(len(hs)), [f"{h:g} mm" for h, _ in hs])
        axes[0, col].axhline(0.95, color="k", lw=0.8, ls="--")
        axes[1, col].axhline(0.5, color="k", lw=0.8, ls="--")
        fa = ", ".join(
            f"{r.split('/')[0]} {scores[f'{r}/{cond}']['false_alarms_per_trial']:.2f}"
            for r in FIGURE_ROWS
            if f"{r}/{cond}" in scores
        )
        axes[0, col].set_title(
            f"held-out test trials, {cond} physics\nFA/trial: {fa}", fontsize="medium"
        )
        axes[0, col].set_ylabel("detection rate ([-0.25, +1.0] s)")
        axes[1, col].set_ylabel("median decision latency after contact (s)")
        axes[1, col].set_yscale("log")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, [lb.split(" (")[0] for lb in labels], loc="outside lower center", ncols=4)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    return path


def write_docs(
    path: Path,
    block: str,
    markers: tuple[str, str] = (DOCS_BEGIN, DOCS_END),
    heading: str = "Held-out scores (generated by experiments/tune_detector.py)",
) -> None:
    """Replace the generated block between ``markers`` in ``path`` (append it under
    ``heading`` when absent)."""
    begin, end = markers
    text = path.read_text()
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + f"\n\n## {heading}\n\n" + block + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def provenance(sets, fit, record, results, fingerprint: str) -> dict:
    """The profile's provenance record."""
    return {
        "method": "experiments/tune_detector.py",
        "paddysim_version": __version__,
        "physics_fingerprint": fingerprint,
        "seed_ranges": {k: list(v) for k, v in SEED_RANGES.items()},
        "identification": {
            "seeds": [s.seed for s in IDENT_SPECS],
            "height_mm": 0,
            "fitted": list(fit.fitted),
            "nis_mean": fit.nis_mean,
            "use_gyro": True,
        },
        "sets": {
            name: {
                "trials": len(specs),
                "perturbed": sum(s.perturbed for s in specs),
                "seeds": [min(s.seed for s in specs), max(s.seed for s in specs)],
            }
            for name, specs in sets.items()
        },
        "logistic": record,
        "objective": "paper and baselines: detection rate - FA/trial - 0.5 x mean |timing "
        "error| (training); logistic: rate - 3 FA/trial - latency excess over 0.5 s median "
        "/ 1.0 s p95 (validation)",
        "held_out": {"scores": {k: v.to_dict() for k, v in results.items()}},
    }


LEVER_DOCS = (
    "<!-- tune_detector: paper levers (generated) -->",
    "<!-- tune_detector: paper levers end -->",
)
#: Rows scored on the levers' fresh test block: the chosen paper rule offline and online,
#: the gyro-aided variant and the clock (the null baseline).
LEVER_ROWS = (
    ("paper", DEFAULT_WAVELET, "offline"),
    ("paper", DEFAULT_WAVELET, "online"),
    ("paper-gyro", DEFAULT_WAVELET, "offline"),
    ("clock", DEFAULT_WAVELET, "online"),
)


def levers_markdown(record: dict, results: dict[str, MethodScore], profile, test) -> str:
    """The levers' generated block: training / validation scores of every candidate, the
    choice, then the held-out tables of the chosen rule on the fresh test block."""
    lines = [
        LEVER_DOCS[0],
        "",
        f"Candidates tuned on the {record['training_trials']} training trials, chosen on the "
        f"{record['validation_trials']} validation trials by the tuner's objective (detection "
        "rate - FA/trial - 0.5 x mean |error|); the paper's rule offline, Paul.",
        "",
        "| candidate | guard | edge thresholds | free thresholds | training objective "
        "| validation objective | validation rate | validation FA / trial "
        "| validation median \\|error\\| |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, c in record["candidates"].items():
        r, v = c["rule"], c["validation"]
        guard = f"coi x {r['coi_margin']:g}" if r["guard"] == "coi" else f"fixed {r['guard_s']:g} s"
        edge = (
            f"{r['edge_peak_db']:g} dB / {r['edge_drop_db']:g} dB within {r['edge_window_s']:g} s"
            if r["edge_window_s"] > 0
            else "-"
        )
        lines.append(
            f"| {name}{' (chosen)' if name == record['chosen'] else ''} | {guard} | {edge} "
            f"| {r['accel_peak_db']:g} dB / {r['beta_drop_db']:g} dB "
            f"| {c['training']['objective']:+.3f} | {v['objective']:+.3f} "
            f"| {_f(v['detection_rate'])} | {_f(v['false_alarms_per_trial'])} "
            f"| {_f(v['abs_error_median_s'])} s |"
        )
    block = tables_markdown(results, test, markers=("", ""))
    timing = offline_timing_markdown(profile, test)
    lines += ["", block.strip(), timing, "", LEVER_DOCS[1]]
    return "\n".join(lines)


def run_paper_levers(args) -> None:
    """``--paper-levers``: tune the two levers (:func:`tune_paper_levers`) on the cached
    training trials, choose on validation, write the profile's ``paper_filter`` section
    only (every other section as it was), score the chosen rule once on the fresh test
    block and write its generated block into the docs."""
    profile = load_profile(args.out)
    before = profile_to_dict(profile)
    sets = plan_sets(not args.no_perturb)
    run: Callable[[str, Sequence[TrialSpec]], list[Trial]] = lambda name, specs: simulate(  # noqa: E731
        specs, args.workers, args.cache, name
    )
    train, val = run("training", sets["training"]), run("validation", sets["validation"])
    chosen, record = tune_paper_levers(profile.paper_filter, train, val)
    test = run("test (levers)", lever_test_specs())
    record["test_seeds"] = [min(s.spec.seed for s in test), max(s.spec.seed for s in test)]
    pf = profile.paper_filter.with_decision(DEFAULT_WAVELET, chosen)
    new = replace(profile, paper_filter=pf)
    FAILURES.clear()
    results = held_out(new, test, LEVER_ROWS)
    record["held_out"] = {k: v.to_dict() for k, v in results.items()}
    pf = replace(pf, provenance={**profile.paper_filter.provenance, "levers": record})
    new = replace(profile, paper_filter=pf)
    after = profile_to_dict(new)
    changed = sorted(k for k in after if after[k] != before.get(k))
    assert set(changed) <= {"paper_filter", "decision"}, changed  # decision: new fields only
    save_profile(new, args.out)
    block = levers_markdown(record, results, new, test)
    print(block)
    write_docs(args.docs, block, LEVER_DOCS, "The paper's rule: guard and per-event thresholds")
    print(f"wrote {args.out} and {args.docs}")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--cache", type=Path, default=ROOT / CACHE_DIR)
    ap.add_argument(
        "--out", type=Path, default=ROOT / "src" / "detector" / "profiles" / "paddysim.json"
    )
    ap.add_argument("--docs", type=Path, default=ROOT / "docs" / "detector.md")
    ap.add_argument("--no-perturb", action="store_true", help="nominal physics only")
    ap.add_argument(
        "--refingerprint",
        action="store_true",
        help="only re-fingerprint --out after a change that keeps the reference traces identical",
    )
    ap.add_argument("--plot-only", action="store_true", help=f"only redraw {FIGURE.name}")
    ap.add_argument(
        "--paper-levers",
        action="store_true",
        help="only tune the paper rule's guard and per-event thresholds (issue 20), score them "
        "on their test block and rewrite the profile's paper_filter section",
    )
    args = ap.parse_args(argv)
    if args.paper_levers:
        run_paper_levers(args)
        return
    if args.refingerprint:
        try:
            fingerprint, digest = refingerprint(args.out)
        except TracesChanged as exc:
            raise SystemExit(str(exc)) from None
        print(f"{args.out}: fingerprint {fingerprint}, trace digest {digest}")
        return
    if args.plot_only:
        scores = load_profile(args.out).provenance["held_out"]["scores"]
        print(f"wrote {plot_held_out(scores, FIGURE)}")
        return
    t0 = time.perf_counter()
    fingerprint = physics_fingerprint()
    perturb = not args.no_perturb
    print(f"physics fingerprint {fingerprint}; perturbed trials: {perturb}")
    sets = plan_sets(perturb)
    run: Callable[[str, Sequence[TrialSpec]], list[Trial]] = lambda name, specs: simulate(  # noqa: E731
        specs, args.workers, args.cache, name
    )
    fit = identify_model(run("identification", IDENT_SPECS), args.cache)
    print(
        "  identified: "
        + ", ".join(f"{k}={getattr(fit.params, k):.4g}" for k in fit.fitted)
        + f" (NIS {fit.nis_mean:.2f})"
    )
    train = run("training", sets["training"])
    profile = tune_filter(Profile(name="paddysim", model=fit.params, use_gyro=True), train)
    profile = replace(profile, decision={w: tune_rule(profile, train, w) for w in WAVELET_NAMES})
    profile = replace(
        profile, paper_filter=tune_paper_filter(train, run("validation", sets["validation"]))
    )
    profile = tune_baselines(profile, train)
    profile = tune_clock(profile, train)
    logistic, record = tune_logistic(profile, train, run("validation", sets["validation"]))
    profile = replace(profile, logistic=logistic)
    test = run("test", sets["test"])
    FAILURES.clear()
    results = held_out(profile, test)
    block = tables_markdown(results, test).replace(
        DOCS_END, offline_timing_markdown(profile, test) + "\n\n" + DOCS_END
    )
    print(block)
    prov = provenance(sets, fit, record, results, fingerprint)
    prov = {**prov, "trace_digest": trace_digest(), **profile_record()}
    profile = replace(profile, provenance=prov)
    if args.out.is_file():  # the risk section is experiments/train_risk.py's: keep it
        profile = replace(profile, risk=load_profile(args.out).risk)
    save_profile(profile, args.out)
    write_docs(args.docs, block)
    plot_held_out(prov["held_out"]["scores"], FIGURE)
    assert profile_to_dict(profile)["name"] == "paddysim"
    print(f"wrote {args.out} and {args.docs} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
