"""Fit, choose and score the detector's wheel-channel outputs (issue 18 item 2): the
stranding-risk model with wheel features (profile section ``risk_wheels``), beside the
IMU-only model (``risk``, unchanged), and the stranded-now rule (section ``stranded``).

Trials: those of experiments/train_risk.py (same cache, same seeds: training
14750-14879 / 19750-19879, validation 24750-24821 / 29750-29821, each with the wheel
channels), and its test block 34750-34849 / 39750-39849 (seed registry ``risk_test``),
scored once after every choice was made.

1. The online detector (``logistic``, the profile's) runs on every trial; its hit (the
   scorer's rule) anchors the features, as in train_risk.py (same contact offset: the
   median timing bias on the training trials).
2. Risk: for each feature set (wheels only; IMU + wheels), horizon and L2 penalty, fit on
   the training trials, score on validation (AUC - Brier among the horizons known by
   contact + 1 s in >= 90 % of the validation trials); Platt on validation.
3. Stranded now: a grid of the rule's thresholds (detector.stranded) on the training
   trials, objective = detected within 4 s of the ground-truth stranding time minus 3 x
   false alarms per crossing trial; the best 40 are compared on validation by the same
   objective.  The clock null: "stranded" at a fixed
   delay after the detected contact (the delay with the most training hits).
4. Test block: both risk models (AUC, Brier, 40-60 mm, nominal / perturbed) and the
   stranded-now rule with its clock null; writes experiments/results/risk_wheels/ and
   the profile's ``risk_wheels`` and ``stranded`` sections (only those keys).

    python experiments/train_risk_wheels.py [--workers 2] [--cache DIR] [--no-write-profile]
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import pickle
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.fileio import atomic_path
from detector.profiles import PROFILE_DIR, load_profile
from detector.risk import (
    ALL_FEATURE_NAMES,
    WHEEL_FEATURE_NAMES,
    RiskFeatureParams,
    RiskModel,
)
from detector.stats import fit_platt, wilson_interval
from detector.stranded import StrandedParams, first_fire, stranded_statistics
from detector.trace import MOTOR_ON_LEVEL
from paddysim.evaluation import risk_trials as tr
from paddysim.evaluation.risk_scoring import stranding_fire_time
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import git_head, physics_fingerprint

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "risk_wheels"
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "wheels": WHEEL_FEATURE_NAMES,
    "imu+wheels": ALL_FEATURE_NAMES,
}
HORIZONS_S = (
    0.5,
    0.6,
    0.7,
    0.75,
    0.8,
)  # s after the offset contact time (<= 1.0 s after detection)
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


def detections_cached(trials: list[dict[str, Any]], profile: Any, cache: Path, split: str) -> list:
    """The matched detection of every trial (``train_risk.matched``), cached per detector."""
    sig = tr.detector_signature(profile, "logistic")
    key = hashlib.sha256(
        json.dumps([sig, [(t["job"].seed, t["job"].height_mm) for t in trials]]).encode()
    ).hexdigest()[:16]
    path = cache / f"detections_{split}_{key}.pkl"
    if path.is_file():
        return pickle.loads(path.read_bytes())
    dets = [tr.matched(t, tr.detections(t, "logistic", profile)) for t in trials]
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(dets))
    return dets


def in_range(trial: dict[str, Any]) -> bool:
    """Height within the issue's 40-60 mm."""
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
    """When the ground-truth stranding rule first fires during the motor-on time, s."""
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
    lines = [
        "| model | physics | trials with contact | estimates | stranded | ROC AUC | Brier | "
        "AUC at 50 mm (n, stranded) | known by contact + 1.0 s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for model, per in res.items():
        for name in ("nominal", "perturbed", "all"):
            s = per[name]
            lines.append(
                f"| {model} | {name} | {s['n_trials']} | {s['n_estimates']} | {s['stranded']} | "
                f"{s['auc']:.3f} | {s['brier']:.3f} | {s['auc_50mm']:.3f} ({s['n_50mm']}, "
                f"{s['stranded_50mm']}) | {s['known_by_1s']}/{s['n_trials']} = "
                f"{s['known_by_1s'] / max(s['n_trials'], 1):.2f} |"
            )
    return "\n".join(lines) + "\n"


def stranded_table_md(res: dict[str, dict[str, Any]]) -> str:
    """The held-out stranded-now table (rule and clock null, per physics)."""
    lines = [
        "| output | physics | stranded trials | detected within 4 s (95 % CI) | crossing trials | "
        "false alarms per crossing trial (95 % CI) | delay median (range), s |",
        "|---|---|---|---|---|---|---|",
    ]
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
            lines.append(
                f"| {name} | {phys} | {s['stranded_trials']} | {s['detected']} = "
                f"{s['detected_rate']:.2f} ({lo:.2f}-{hi:.2f}) | {s['crossing_trials']} | "
                f"{s['false_alarms']} = {s['false_alarms_per_crossing']:.2f} ({flo:.2f}-{fhi:.2f}) "
                f"| {delay} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=REPO / CACHE_DIR)
    ap.add_argument("--profile", default="paddysim")
    ap.add_argument("--no-write-profile", action="store_true")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR)
    ap.add_argument("--skip-test", action="store_true", help="train and validate only")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    profile = load_profile(args.profile)
    split_data = {}
    for split in ("train", "val"):
        trials = tr.run_trials(tr.trial_jobs(split), args.cache, args.workers, split)
        dets = detections_cached(trials, profile, args.cache, split)
        split_data[split] = (trials, dets)
    train, d_train = split_data["train"]
    val, d_val = split_data["val"]
    offset = round(tr.contact_offset(train, d_train), 3)
    print(f"contact offset {offset:+.3f} s")

    # --- risk with wheel features -------------------------------------------------------
    best: tuple[float, RiskModel, str] | None = None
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
            if known >= tr.MIN_KNOWN and (best is None or obj > best[0]):
                best = (obj, m, set_name)
    if best is None:
        raise SystemExit("train_risk_wheels: no horizon known by contact + 1 s in 90 % of trials")
    _, wmodel, set_name = best
    r_va = val_rows[wmodel.horizon_s]
    a, b = fit_platt(np.array([wmodel.logit(x) for x in r_va["X"]]), r_va["y"])
    wmodel = replace(wmodel, platt_a=a, platt_b=b)
    print(f"chosen risk_wheels: {set_name}, horizon {wmodel.horizon_s} s, Platt {a:.3f} {b:.3f}")

    # --- stranded now -------------------------------------------------------------------
    _, free_effort, free_speed = tr.flat_drive_calibration(train)
    base = StrandedParams(free_speed=round(free_speed, 3), free_effort=round(free_effort, 3))

    def prepare(trials: list[dict[str, Any]]) -> tuple[list, list]:
        stats = [stranded_statistics(t["imu"], base) for t in trials]
        return stats, [gt_strand_time(t) for t in trials]

    st_train, gt_train = prepare(train)
    st_val, gt_val = prepare(val)
    keys = list(STRANDED_GRID)
    cands = []
    for values in itertools.product(*(STRANDED_GRID[k] for k in keys)):
        p = replace(base, **dict(zip(keys, values, strict=True)))
        fired = [
            first_fire(t["imu"].t, s, p, t["imu"].dt) for t, s in zip(train, st_train, strict=True)
        ]
        o = stranded_outcomes(fired, train, gt_train)
        cands.append((o["detected_rate"] - FA_WEIGHT * o["false_alarms_per_crossing"], p, o))
    cands.sort(key=lambda c: -c[0])
    cands = cands[:N_TO_VALIDATION]
    best_s: tuple[float, StrandedParams, dict[str, Any], dict[str, Any]] | None = None
    for _, p, o_tr in cands:
        fired = [
            first_fire(t["imu"].t, s, p, t["imu"].dt) for t, s in zip(val, st_val, strict=True)
        ]
        o = stranded_outcomes(fired, val, gt_val)
        obj = o["detected_rate"] - FA_WEIGHT * o["false_alarms_per_crossing"]
        if best_s is None or obj > best_s[0]:
            best_s = (obj, p, o_tr, o)
    if best_s is None:
        raise SystemExit("train_risk_wheels: no stranded-now candidate meets the training FA")
    _, sparams, o_tr, o_va = best_s
    print(f"chosen stranded: {sparams}\n train {o_tr}\n val {o_va}")
    # clock null: fixed delay after the detected contact, most training hits
    clock_best = max(
        CLOCK_DELAYS_S,
        key=lambda dly: stranded_outcomes(
            [clock_fire(t, d, dly) for t, d in zip(train, d_train, strict=True)], train, gt_train
        )["detected"],
    )
    print(f"clock null delay {clock_best:.2f} s after the detected contact")

    provenance: dict[str, Any] = {
        "script": "experiments/train_risk_wheels.py",
        "git_head": git_head(REPO),
        "physics_fingerprint": physics_fingerprint(),
        "detector_method": "logistic",
        "detector_signature": tr.detector_signature(profile, "logistic"),
        "train_seeds": f"{tr.SEED_BASE['train']}.. (+{tr.PERTURBED_OFFSET} perturbed)",
        "validation_seeds": f"{tr.SEED_BASE['val']}.. (+{tr.PERTURBED_OFFSET} perturbed)",
    }
    result: dict[str, Any] = {
        "validation_grid": grid,
        "stranded_train": o_tr,
        "stranded_val": o_va,
        "clock_delay_s": clock_best,
    }
    if not args.skip_test:
        trials = tr.run_trials(tr.trial_jobs("test"), args.cache, args.workers, "test")
        test, d_te = trials, detections_cached(trials, profile, args.cache, "test")
        test_in = [i for i, t in enumerate(test) if in_range(t)]
        test, d_te = [test[i] for i in test_in], [d_te[i] for i in test_in]
        held_risk: dict[str, dict[str, Any]] = {}
        for label, model in (("IMU only (risk)", profile.risk), ("wheels (risk_wheels)", wmodel)):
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
                    n = sum(
                        t["t_contact_s"] is not None and t["job"].perturbed == want for t in test
                    )
                per[phys] = risk_scores(rows, p, n, sel)
            held_risk[label] = per
        st_te, gt_te = prepare(test)
        held_str: dict[str, dict[str, Any]] = {}
        fired_rule = [
            first_fire(t["imu"].t, s, sparams, t["imu"].dt)
            for t, s in zip(test, st_te, strict=True)
        ]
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
        md = risk_table_md(held_risk) + "\n" + stranded_table_md(held_str)
        print(md)
        result["heldout_risk"] = held_risk
        result["heldout_stranded"] = held_str
        result["test_seeds"] = f"{tr.SEED_BASE['test']}.. (+{tr.PERTURBED_OFFSET} perturbed)"
        args.out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(args.out_dir / "heldout.md") as tmp:
            tmp.write_text(md)
        provenance["heldout"] = {
            "seeds": result["test_seeds"],
            "risk_wheels": held_risk["wheels (risk_wheels)"],
            "risk": held_risk["IMU only (risk)"],
            "stranded": held_str["stranded now (rule)"],
        }
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out_dir / "result.json") as tmp:
        tmp.write_text(json.dumps(result, indent=1, default=str) + "\n")
    wmodel = replace(
        wmodel,
        provenance={
            **provenance,
            "feature_set": set_name,
            "selection": "max validation AUC - Brier over set x "
            "horizon x l2, >= 90 % known by contact + 1 s; Platt "
            "on validation",
        },
    )
    sparams = replace(
        sparams,
        provenance={
            **provenance,
            "train": o_tr,
            "validation": o_va,
            "selection": f"best {N_TO_VALIDATION} of the grid on "
            f"training by detected - {FA_WEIGHT} x FA per "
            "crossing trial, the best of them on validation",
        },
    )
    if not args.no_write_profile:
        path = PROFILE_DIR / f"{args.profile}.json"
        data = json.loads(path.read_text())
        data["risk_wheels"] = wmodel.to_dict()
        data["stranded"] = sparams.to_dict()
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        print(f"wrote the risk_wheels and stranded sections of {path}")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
