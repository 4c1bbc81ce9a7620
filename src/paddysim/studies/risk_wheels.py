"""The detector's wheel-channel outputs: the stranding-risk model with wheel features
(profile section ``risk_wheels``), beside the IMU-only model (``risk``, unchanged), and the
stranded-now rule (section ``stranded``).

The trials are those of :mod:`paddysim.studies.risk_trials` (same cache, same seeds),
with a fresh test block scored once after every choice was made.  The steps: the online
detector's hit anchors the features (:func:`detections_cached`); the risk model per
feature set, horizon and penalty chosen on validation (:func:`choose_risk_wheels`); the
stranded-now rule's thresholds on a grid, the best on training compared on validation
(:func:`choose_stranded`), against a clock null (:func:`clock_delay`); the held-out
scores (:func:`heldout_risk`, :func:`heldout_stranded`) and the profile's two sections
(:func:`write_profile_sections`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import pickle
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.assessment.risk import (
    ALL_FEATURE_NAMES,
    WHEEL_FEATURE_NAMES,
    RiskFeatureParams,
    RiskModel,
)
from detector.assessment.stranded import StrandedParams, first_fire, stranded_statistics
from detector.fileio import atomic_path
from detector.profiles import PROFILE_DIR
from detector.stats import fit_platt, wilson_interval
from detector.trace import MOTOR_ON_LEVEL
from paddysim.evaluation.risk_scoring import stranding_fire_time
from paddysim.markdown import md_table
from paddysim.studies import risk_trials as tr
from paddysim.studies.risk import SCORE_HEADER, score_cells

FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "wheels": WHEEL_FEATURE_NAMES,
    "imu+wheels": ALL_FEATURE_NAMES,
}
# s after the offset contact time (<= 1.0 s after detection; 0.9 and 1.0 s fit only a
# detector whose contact offset is <= 0.1 s and 0 s: the wheel-aware one's)
HORIZONS_S = (0.5, 0.6, 0.7, 0.75, 0.8, 0.9, 1.0)
L2_GRID = (0.1, 1.0, 10.0, 30.0)
HEIGHT_RANGE_MM = (40.0, 60.0)  # the scored range
STRANDED_TOLERANCE_S = 4.0  # s, |stranded-now - ground-truth stranding| of a detection
FA_WEIGHT = 3.0  # validation objective: detected - 3 x false alarms per crossing trial
STRANDED_GRID: dict[str, tuple[float, ...]] = {
    "min_pitch_rad": tuple(math.radians(d) for d in (5.0, 6.0, 7.0)),
    "max_rate_std": (0.05, 0.08),
    "min_speed_ratio": (0.9, 0.93, 0.95, 0.97),
    "max_effort_rise": (0.05, 0.1, 0.15),
    "hold_s": (0.5, 1.0, 2.0),
    "blocked_max_speed_ratio": (0.85, 0.9),
    "blocked_min_effort_rise": (0.1, 0.2),
    "blocked_hold_s": (2.0, 3.0, 5.0),
}
N_TO_VALIDATION = 40  # best training candidates compared on validation
CLOCK_DELAYS_S = tuple(np.arange(1.0, 12.01, 0.25))  # s after the detected contact


def detections_cached(
    trials: list[dict[str, Any]],
    profile: Any,
    cache: Path,
    split: str,
    method: str = "logistic",
) -> list:
    """The matched detection of every trial (:func:`~paddysim.studies.risk_trials.matched`)
    by the online ``method``, cached in ``cache`` per detector signature and trial set."""
    sig = tr.detector_signature(profile, method)
    key = hashlib.sha256(
        json.dumps([sig, [(t["job"].seed, t["job"].height_mm) for t in trials]]).encode()
    ).hexdigest()[:16]
    path = cache / f"detections_{split}_{key}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    dets = [tr.matched(t, tr.detections(t, method, profile)) for t in trials]
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(dets))
    return dets


def in_range(trial: dict[str, Any]) -> bool:
    """Height within the scored 40-60 mm."""
    lo, hi = HEIGHT_RANGE_MM
    return lo <= trial["job"].height_mm <= hi


def feature_rows(
    trials: list[dict[str, Any]], dets: list, horizon_s: float, offset_s: float
) -> dict[str, np.ndarray]:
    """All features (ALL_FEATURE_NAMES) at each matched detection (finite rows only)."""
    r = tr.risk_rows(trials, dets, horizon_s, offset_s, ALL_FEATURE_NAMES)
    return {
        "X": r.X,
        "y": r.y,
        "h": r.h,
        "perturbed": r.perturbed,
        "lat": r.t_risk_after_contact,
        "idx": r.index,
    }


def fit(
    rows: dict[str, np.ndarray], names: tuple[str, ...], horizon: float, offset: float, l2: float
) -> RiskModel:
    """L2 logistic regression on the standardised ``names`` columns of the training rows."""
    cols = [ALL_FEATURE_NAMES.index(n) for n in names]
    return tr.fit_risk_model(rows["X"][:, cols], rows["y"], names, horizon, offset, l2)


def predict(model: RiskModel, rows: dict[str, np.ndarray]) -> np.ndarray:
    """p_stranded per row (a model on IMU features only gets the IMU columns)."""
    return np.array([model.probability(x) for x in rows["X"]])


def risk_scores(
    rows: dict[str, np.ndarray], p: np.ndarray, n_trials: int, sel: np.ndarray | None = None
) -> dict[str, Any]:
    """AUC, Brier, AUC at 50 mm, known by contact + 1 s (of ``n_trials`` with contact)."""
    sel = np.ones(len(rows["y"]), dtype=bool) if sel is None else sel
    scores = tr.risk_scores(rows["y"][sel], p[sel], rows["h"][sel], rows["lat"][sel])
    return {"n_trials": n_trials, **scores}


def gt_strand_time(trial: dict[str, Any]) -> float | None:
    """When the ground-truth stranding rule first fires during the motor-on time, s: the
    scorer's rule (:func:`paddysim.evaluation.risk_scoring.stranding_fire_time`, as
    ``paddysim score`` applies it to a trial file) on the cached ground truth, the
    motor-on time read off the IMU's motor channel (first to last sample above
    ``MOTOR_ON_LEVEL``; a trial file's is its configured schedule)."""
    imu, gt = trial["imu"], trial["gt"]
    on = np.flatnonzero(imu.motor > MOTOR_ON_LEVEL)
    if on.size == 0:
        return None
    g = {
        "t": np.asarray(gt["t"], dtype=float),
        "pos": np.asarray(gt["pos"], dtype=float),
        "ridge_normal": np.asarray(gt["ridge_normal"], dtype=float),
        "ridge_normal_t": np.asarray(gt["t"], dtype=float),
    }
    return stranding_fire_time(g, float(imu.t[on[0]]), float(imu.t[on[-1]]))


def stranded_outcomes(
    fired: list[float | None], trials: list[dict[str, Any]], t_gt: list[float | None]
) -> dict[str, Any]:
    """Detected within STRANDED_TOLERANCE_S on stranded trials; false alarms on crossing
    trials (any output); delay = output - ground-truth time of the detected ones."""
    hits, n_str, fa, fa_transient, n_cross, delays = 0, 0, 0, 0, 0, []
    for f, t, g in zip(fired, trials, t_gt, strict=True):
        near = f is not None and g is not None and abs(f - g) <= STRANDED_TOLERANCE_S
        if t["stranded"]:
            n_str += 1
            if near:
                hits += 1
                delays.append(f - g)
        else:
            n_cross += 1
            fa += int(f is not None)
            fa_transient += int(near)  # the ground-truth rule fired too (stuck, then crossed)
    return {
        "stranded_trials": n_str,
        "detected": hits,
        "detected_rate": hits / n_str if n_str else math.nan,
        "crossing_trials": n_cross,
        "false_alarms": fa,
        "false_alarms_per_crossing": fa / n_cross if n_cross else math.nan,
        "false_alarms_at_transient_stranding": fa_transient,
        "delay_median_s": float(np.median(delays)) if delays else None,
        "delay_range_s": [float(min(delays)), float(max(delays))] if delays else None,
    }


def clock_fire(trial: dict[str, Any], det: Any, delay_s: float) -> float | None:
    """The clock null: "stranded" ``delay_s`` after the detected contact (None without a
    detection or when that is after the motor stops)."""
    if det is None:
        return None
    imu = trial["imu"]
    t = det.t_collision_s + delay_s
    on = np.flatnonzero(imu.motor > MOTOR_ON_LEVEL)
    return t if on.size and t <= imu.t[on[-1]] else None


def risk_table_md(res: dict[str, dict[str, Any]]) -> str:
    """The held-out risk table (both models, per physics)."""
    header = ("model", "physics", *SCORE_HEADER)
    rows = [
        [model, name, *score_cells(per[name])]
        for model, per in res.items()
        for name in ("nominal", "perturbed", "all")
    ]
    return md_table(header, rows) + "\n"


def stranded_table_md(res: dict[str, dict[str, Any]]) -> str:
    """The held-out stranded-now table (rule and clock null, per physics)."""
    header = (
        "output",
        "physics",
        "stranded trials",
        "detected within 4 s (95 % CI)",
        "crossing trials",
        "false alarms per crossing trial (95 % CI)",
        "delay median (range), s",
    )
    rows = []
    for name, per in res.items():
        for phys in ("nominal", "perturbed", "all"):
            s = per[phys]
            lo, hi = wilson_interval(s["detected"], s["stranded_trials"])
            flo, fhi = wilson_interval(s["false_alarms"], s["crossing_trials"])
            delay = (
                "-"
                if s["delay_median_s"] is None
                else f"{s['delay_median_s']:+.2f} ({s['delay_range_s'][0]:+.2f} to "
                f"{s['delay_range_s'][1]:+.2f})"
            )
            rows.append(
                [
                    name,
                    phys,
                    str(s["stranded_trials"]),
                    f"{s['detected']} = {s['detected_rate']:.2f} ({lo:.2f}-{hi:.2f})",
                    str(s["crossing_trials"]),
                    f"{s['false_alarms']} = {s['false_alarms_per_crossing']:.2f} "
                    f"({flo:.2f}-{fhi:.2f})",
                    delay,
                ]
            )
    return md_table(header, rows) + "\n"


# -- the steps ----------------------------------------------------------------------------


def choose_risk_wheels(
    train: list[dict[str, Any]],
    d_train: list,
    val: list[dict[str, Any]],
    d_val: list,
    offset: float,
) -> tuple[RiskModel, str, list[dict[str, Any]]]:
    """The best (feature set, horizon, l2) by validation AUC - Brier among the horizons
    known by contact + 1 s in >= MIN_KNOWN of the validation trials, Platt-recalibrated
    on validation: (the model, its feature set's name, every grid point's scores)."""
    candidates: list[tuple[float, float, tuple[RiskModel, str]]] = []
    grid: list[dict[str, Any]] = []
    val_rows: dict[float, dict[str, np.ndarray]] = {}
    n_val_contact = sum(t["t_contact_s"] is not None for t in val)
    for horizon in HORIZONS_S:
        if horizon + offset > RiskFeatureParams().max_horizon_s + 1e-9:
            continue
        r_tr = feature_rows(train, d_train, horizon, offset)
        r_va = feature_rows(val, d_val, horizon, offset)
        val_rows[horizon] = r_va
        known = float(np.count_nonzero(r_va["lat"] <= tr.KNOWN_BY_S + 1e-9)) / max(n_val_contact, 1)
        for (set_name, names), l2 in itertools.product(FEATURE_SETS.items(), L2_GRID):
            m = fit(r_tr, names, horizon, offset, l2)
            s = risk_scores(r_va, predict(m, r_va), n_val_contact)
            obj = s["auc"] - s["brier"]
            grid.append({"set": set_name, "horizon_s": horizon, "l2": l2, "known": known, **s})
            print(
                f"  {set_name:10s} h {horizon:.1f} l2 {l2:g}: val AUC {s['auc']:.3f} "
                f"Brier {s['brier']:.3f} known {known:.2f}"
            )
            candidates.append((known, obj, (m, set_name)))
    wmodel, set_name = tr.choose_known(candidates, "train_risk_wheels")
    r_va = val_rows[wmodel.horizon_s]
    a, b = fit_platt(np.array([wmodel.logit(x) for x in r_va["X"]]), r_va["y"])
    wmodel = replace(wmodel, platt_a=a, platt_b=b)
    print(f"chosen risk_wheels: {set_name}, horizon {wmodel.horizon_s} s, Platt {a:.3f} {b:.3f}")
    return wmodel, set_name, grid


def base_stranded_params(train: list[dict[str, Any]]) -> StrandedParams:
    """The stranded-now rule's defaults with the free-running effort and wheel speed of
    the training trials' flat driving
    (:func:`~paddysim.studies.risk_trials.flat_drive_calibration`)."""
    _, free_effort, free_speed = tr.flat_drive_calibration(train)
    return StrandedParams(free_speed=round(free_speed, 3), free_effort=round(free_effort, 3))


def prepare(trials: list[dict[str, Any]], base: StrandedParams) -> tuple[list, list]:
    """The stranded-now statistics of every trial and its ground-truth stranding time."""
    stats = [stranded_statistics(t["imu"], base) for t in trials]
    return stats, [gt_strand_time(t) for t in trials]


def _fired(trials: list[dict[str, Any]], stats: list, p: StrandedParams) -> list[float | None]:
    return [first_fire(t["imu"].t, s, p, t["imu"].dt) for t, s in zip(trials, stats, strict=True)]


def choose_stranded(
    train: list[dict[str, Any]],
    val: list[dict[str, Any]],
    base: StrandedParams,
    prepared_train: tuple[list, list],
    prepared_val: tuple[list, list],
) -> tuple[StrandedParams, dict[str, Any], dict[str, Any]]:
    """The stranded-now thresholds: the best ``N_TO_VALIDATION`` of ``STRANDED_GRID`` on
    training by detected - FA_WEIGHT x false alarms per crossing trial, the best of them
    on validation (``prepared_*``: :func:`prepare` of each split with ``base``): (the
    parameters, their training and validation outcomes)."""
    st_train, gt_train = prepared_train
    st_val, gt_val = prepared_val
    keys = list(STRANDED_GRID)
    cands = []
    for values in itertools.product(*(STRANDED_GRID[k] for k in keys)):
        p = replace(base, **dict(zip(keys, values, strict=True)))
        o = stranded_outcomes(_fired(train, st_train, p), train, gt_train)
        cands.append((o["detected_rate"] - FA_WEIGHT * o["false_alarms_per_crossing"], p, o))
    cands.sort(key=lambda c: -c[0])
    cands = cands[:N_TO_VALIDATION]
    best_s: tuple[float, StrandedParams, dict[str, Any], dict[str, Any]] | None = None
    for _, p, o_tr in cands:
        o = stranded_outcomes(_fired(val, st_val, p), val, gt_val)
        obj = o["detected_rate"] - FA_WEIGHT * o["false_alarms_per_crossing"]
        if best_s is None or obj > best_s[0]:
            best_s = (obj, p, o_tr, o)
    if best_s is None:
        raise SystemExit("train_risk_wheels: no stranded-now candidate meets the training FA")
    _, sparams, o_tr, o_va = best_s
    print(f"chosen stranded: {sparams}\n train {o_tr}\n val {o_va}")
    return sparams, o_tr, o_va


def clock_delay(train: list[dict[str, Any]], d_train: list, gt_train: list) -> float:
    """The clock null's delay after the detected contact, s: most training hits."""
    clock_best = max(
        CLOCK_DELAYS_S,
        key=lambda dly: stranded_outcomes(
            [clock_fire(t, d, dly) for t, d in zip(train, d_train, strict=True)], train, gt_train
        )["detected"],
    )
    print(f"clock null delay {clock_best:.2f} s after the detected contact")
    return clock_best


def heldout_risk(
    test: list[dict[str, Any]], d_te: list, models: dict[str, RiskModel]
) -> dict[str, dict[str, Any]]:
    """Each model's held-out scores per physics (nominal, perturbed, all)."""
    held_risk: dict[str, dict[str, Any]] = {}
    for label, model in models.items():
        rows = feature_rows(test, d_te, model.horizon_s, model.features.contact_offset_s)
        p = predict(model, rows)
        per: dict[str, Any] = {}
        for phys in ("nominal", "perturbed", "all"):
            if phys == "all":
                sel = np.ones(len(rows["y"]), dtype=bool)
                n = sum(t["t_contact_s"] is not None for t in test)
            else:
                want = phys == "perturbed"
                sel = rows["perturbed"] == want
                n = sum(t["t_contact_s"] is not None and t["job"].perturbed == want for t in test)
            per[phys] = risk_scores(rows, p, n, sel)
        held_risk[label] = per
    return held_risk


def heldout_stranded(
    test: list[dict[str, Any]],
    d_te: list,
    base: StrandedParams,
    sparams: StrandedParams,
    clock_best: float,
) -> dict[str, dict[str, Any]]:
    """The stranded-now rule's and the clock null's held-out outcomes per physics."""
    st_te, gt_te = prepare(test, base)
    held_str: dict[str, dict[str, Any]] = {}
    fired_rule = _fired(test, st_te, sparams)
    fired_clock = [clock_fire(t, d, clock_best) for t, d in zip(test, d_te, strict=True)]
    for label, fired in (
        ("stranded now (rule)", fired_rule),
        (f"clock null ({clock_best:.2f} s after detection)", fired_clock),
    ):
        per = {}
        for phys in ("nominal", "perturbed", "all"):
            sel = [
                i
                for i, t in enumerate(test)
                if phys == "all" or t["job"].perturbed == (phys == "perturbed")
            ]
            per[phys] = stranded_outcomes(
                [fired[i] for i in sel], [test[i] for i in sel], [gt_te[i] for i in sel]
            )
        held_str[label] = per
    return held_str


def write_profile_sections(profile: str, wmodel: RiskModel, sparams: StrandedParams) -> Path:
    """Write the ``risk_wheels`` and ``stranded`` sections (only those keys) of the named
    profile; returns its path."""
    path = PROFILE_DIR / f"{profile}.json"
    data = json.loads(path.read_text())
    data["risk_wheels"] = wmodel.to_dict()
    data["stranded"] = sparams.to_dict()
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return path


#: Bins of the reliability diagram (forecast p_stranded, 1).
RELIABILITY_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def reliability(p: np.ndarray, y: np.ndarray) -> list[dict[str, Any]]:
    """Per :data:`RELIABILITY_BINS` bin of the forecasts ``p``: the number of forecasts,
    their mean and the observed stranded fraction of outcomes ``y`` (empty bins left
    out)."""
    p, y = np.asarray(p, dtype=float), np.asarray(y, dtype=float)
    out = []
    edges = RELIABILITY_BINS
    for k, (lo, hi) in enumerate(itertools.pairwise(edges)):
        sel = (p >= lo) & ((p < hi) if k < len(edges) - 2 else (p <= hi))
        if sel.any():
            out.append(
                {
                    "bin": [lo, hi],
                    "n": int(sel.sum()),
                    "mean_p": float(p[sel].mean()),
                    "observed": float(y[sel].mean()),
                    "stranded": int(y[sel].sum()),
                }
            )
    return out


def plot_reliability(curves: dict[str, list[dict[str, Any]]], out_path: Path, title: str) -> Path:
    """The reliability diagram of each model's :func:`reliability` bins (PNG, written
    atomically): observed stranded fraction (95 % Wilson interval) against the mean
    forecast, the diagonal for perfect calibration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 4.4))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="calibrated")
    for (name, bins), marker in zip(curves.items(), ("o", "s", "^"), strict=False):
        x = np.array([b["mean_p"] for b in bins])
        obs = np.array([b["observed"] for b in bins])
        ci = np.array([wilson_interval(b["stranded"], b["n"]) for b in bins])
        ax.errorbar(x, obs, yerr=[obs - ci[:, 0], ci[:, 1] - obs], marker=marker, capsize=3,
                    label=name)  # fmt: skip
        for b, xi, oi in zip(bins, x, obs, strict=True):
            ax.annotate(str(b["n"]), (xi, oi), textcoords="offset points", xytext=(5, -10),
                        fontsize=7)  # fmt: skip
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("forecast p_stranded (bin mean)")
    ax.set_ylabel("observed stranded fraction")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return out_path
