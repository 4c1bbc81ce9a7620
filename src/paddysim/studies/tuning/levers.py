"""The paper rule's two levers: the guard that follows the cone of influence of the motor
edges (A) and per-event thresholds near them (B), tuned on training trials and chosen on
validation trials against the current rule."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from detector.decision import TIMING_FEATURES, DecisionParams
from detector.decision.band_power import band_powers
from detector.decision.paper_filter import PaperFilter
from detector.decision.paper_rule import run_filter
from detector.estimation.model import ModelParams
from detector.spectral.wavelets import DEFAULT_WAVELET
from paddysim.studies.tuning.rule import (
    RULE_DROP_DB,
    RULE_PEAK_DB,
    RULE_SEARCH_WINDOWS_S,
    recentre_lag,
    rule_detections,
)
from paddysim.studies.tuning.scoring import objective, score
from paddysim.studies.tuning.tables import cell
from paddysim.trial.record import TrialRecord

#: Lever A: multiples of the wavelet's e-folding time the "coi" guard keeps off an edge.
LEVER_COI_MARGINS = (0.25, 0.5, 0.75, 1.0, 1.5)


#: Lever B: the motor-edge windows (s) with their own thresholds, the fixed guards (s)
#: tried with them, and the edge windows' beta-drop grid (dB; the motor edges change beta
#: by 13-21 dB, the collision by about 6 dB: docs/replicate/report.md, Table 3).
LEVER_EDGE_WINDOWS_S = (4.0, 5.0, 6.0)


LEVER_GUARDS_S = (1.0, 2.0, 3.0)


LEVER_EDGE_DROP_DB = (2.0, 4.0, 6.0, 9.0, 12.0)


def lever_cache(
    model: ModelParams, trials: Sequence[TrialRecord], d: DecisionParams, wavelet: str
) -> list[tuple[TrialRecord, Any, Any]]:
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


def search_rule(
    cache: Sequence[tuple[TrialRecord, Any, Any]],
    start: DecisionParams,
    grids: Sequence[Sequence[dict]],
    lobe_s: float,
) -> tuple[DecisionParams, float]:
    """Coordinate search of the rule on precomputed ``cache``: each grid a list of field
    overrides tried on the best so far (``recentre_lag`` on the lag); returns (best, obj)."""
    best, best_obj = start, -math.inf

    def consider(d: DecisionParams) -> None:
        nonlocal best, best_obj
        d = recentre_lag(cache, d)
        obj = objective(
            score(
                [c[0] for c in cache],
                rule_detections(cache, d),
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


def threshold_grid() -> list[dict]:
    return [
        {"accel_peak_db": p, "beta_drop_db": q}
        for p, q in itertools.product(RULE_PEAK_DB, RULE_DROP_DB)
    ]


def timing_grid(lobe_s: float) -> list[dict]:
    return [
        {"timing": tm, "smooth_s": float(sm), "onset_search_s": se}
        for tm, sm, se in itertools.product(
            TIMING_FEATURES, (0.5, 0.75, lobe_s, 1.0), RULE_SEARCH_WINDOWS_S
        )
    ]


def edge_grid(guards_s: Sequence[float]) -> list[dict]:
    return [
        {"guard_s": g, "edge_window_s": w, "edge_peak_db": p, "edge_drop_db": q}
        for g, w, p, q in itertools.product(
            guards_s, LEVER_EDGE_WINDOWS_S, RULE_PEAK_DB, LEVER_EDGE_DROP_DB
        )
    ]


def lever_scores(
    model: ModelParams,
    d: DecisionParams,
    trials: Sequence[TrialRecord],
    wavelet: str = DEFAULT_WAVELET,
) -> dict:
    """Offline scores of the paper's rule ``d`` on ``trials``: objective, detection rate,
    FA/trial, median |error| (s)."""
    cache = lever_cache(model, trials, d, wavelet)
    agg = score(trials, rule_detections(cache, d), "paper", wavelet, "offline")
    return {
        "objective": objective(agg),
        "detection_rate": agg.detection_rate,
        "false_alarms_per_trial": agg.false_alarms_per_trial,
        "abs_error_median_s": agg.abs_error_median_s,
    }


def tune_paper_levers(
    pf: PaperFilter, train: Sequence[TrialRecord], val: Sequence[TrialRecord]
) -> tuple[DecisionParams, dict]:
    """The two levers on the paper's rule (Paul), tuned on ``train``, chosen on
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
    thr, tim = threshold_grid(), timing_grid(lobe_s)
    cands: dict[str, tuple[DecisionParams, float]] = {}
    fixed = lever_cache(model, train, cur, DEFAULT_WAVELET)
    cands["current"] = (cur, search_rule(fixed, cur, [], lobe_s)[1])
    best_a: tuple[DecisionParams, float] | None = None
    coi_caches = {}
    for m in LEVER_COI_MARGINS:
        start = replace(cur, guard="coi", coi_margin=m)
        coi_caches[m] = lever_cache(model, train, start, DEFAULT_WAVELET)
        d, obj = search_rule(coi_caches[m], start, [thr, tim, thr], lobe_s)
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
    d_b, obj_b = search_rule(fixed_b, fixed_cur, [edge_grid(LEVER_GUARDS_S), thr, tim, thr], lobe_s)
    cands["B: per-event thresholds"] = (d_b, obj_b)
    print(f"  lever B: training {obj_b:+.3f}")
    a = best_a[0]
    d_ab, obj_ab = search_rule(
        coi_caches[a.coi_margin], a, [edge_grid((a.guard_s,)), thr, tim], lobe_s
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
            f"median |err| {cell(v['abs_error_median_s'])} s)"
        )
    chosen = max(
        cands, key=lambda k: (record["candidates"][k]["validation"]["objective"], k == "current")
    )
    record["chosen"] = chosen
    record["chosen_on"] = "validation (objective: rate - FA/trial - 0.5 mean |error|)"
    record["training_trials"], record["validation_trials"] = len(train), len(val)
    return cands[chosen][0], record
