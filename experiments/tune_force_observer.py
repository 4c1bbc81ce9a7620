"""Calibrate and tune the force observer (``detector.estimation.force_observer``).

On the force round's trials (``paddysim.studies.force_trials``; MCAP files read back as
``paddysim score`` reads them, the truth from their ground-truth topics):

1. Calibrate on training (14900-14921 / 19900-19921) over free driving (motor on for
   > 1 s, before contact): the free-driving effort and wheel speed (medians per wheel),
   the servo law's slope (median per-wheel least-squares slope of effort on speed), the
   effective rolling radius (median true forward speed / median wheel speed) and the
   water drag per speed (least squares of the true drag on the true speed).
2. The lever (extra wheel torque per newton of push): the training trials' median
   ratio of the observer's mean push over the first 2 s to the true one, applied to
   the starting lever twice (the ratio is linear in 1 / lever).
3. Grid on training: the servo weight x the learning freeze x the accelerometer term x
   the unconditional learning time;
   objective: the median window correlation minus the median relative error of the mean
   push (``paddysim.evaluation.force_quality``); the best three go to validation
   (24900-24921 / 29900-29921), where the best objective is chosen.

Prints the calibration, the grid and the choice as JSON (the profile's
``force_observer`` section records them).

    python experiments/tune_force_observer.py [--trials DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.estimation.force_observer import ForceObserverParams, estimate_force
from detector.io import ReadOptions, read_trace
from paddysim.evaluation.force_quality import (
    ForceQualityParams,
    cleared_time,
    resisting_force,
    window_quality,
)
from paddysim.studies.force_trials import simulate_split
from paddysim.trial.record import TrialRecord

REPO = Path(__file__).resolve().parents[1]
TRIALS = REPO / "experiments" / "results" / "force_observer" / "trials"
SERVO_WEIGHT = (0.0, 0.25, 0.5, 0.75, 1.0)
FREEZE_N = (1.5, 2.5, 4.0)
USE_ACCEL = (False, True)
LEARN_S = (0.5, 1.0, 2.0)
FREE_AFTER_START_S = 1.0  # s


def load(split: str, trials: Path) -> list[dict[str, Any]]:
    """The split's trials: trace, contact and cleared times, the true push at the IMU
    times and the true forward speed and drag."""
    out = []
    for path in simulate_split(split, trials):
        rec = TrialRecord.from_file(path)
        tr = read_trace(path, "mcap", ReadOptions())
        gt = dict(rec.gt or {})
        tf, f = resisting_force(gt)  # type: ignore[misc]
        t = tr.t
        out.append(
            {
                "name": path.stem,
                "trace": tr,
                "t_contact": rec.t_contact_s,
                "t_cleared": cleared_time(gt, dict(rec.parameters)),
                "f_true": np.interp(t, tf, f, left=0.0, right=0.0),
                "v_true": np.interp(t, gt["t"], np.asarray(gt["linvel"], dtype=float)[:, 0]),
                "drag": np.interp(t, gt["drag_t"], np.asarray(gt["drag"], dtype=float)[:, 0]),
            }
        )
    return out


def free_mask(d: dict[str, Any]) -> np.ndarray:
    """Free driving: motor on for more than FREE_AFTER_START_S, before contact."""
    tr = d["trace"]
    on = np.flatnonzero(tr.motor > 0.5)
    end = d["t_contact"] if d["t_contact"] is not None else tr.t[on[-1]]
    return (tr.motor > 0.5) & (tr.t >= tr.t[on[0]] + FREE_AFTER_START_S) & (tr.t < end)


def calibrate(train: list[dict[str, Any]]) -> dict[str, float]:
    """The free-driving calibration of step 1."""
    effort, speed, slope, radius, v_all, drag_all = [], [], [], [], [], []
    for d in train:
        free = free_mask(d)
        if np.count_nonzero(free) < 40:
            continue
        wh = d["trace"].wheels
        for w in range(2):
            effort.append(float(np.median(wh.effort[free, w])))
            speed.append(float(np.median(wh.velocity[free, w])))
            slope.append(float(np.polyfit(wh.velocity[free, w], wh.effort[free, w], 1)[0]))
        radius.append(float(np.median(d["v_true"][free]) / np.median(wh.velocity[free])))
        v_all.append(d["v_true"][free])
        drag_all.append(d["drag"][free])
    v, dr = np.concatenate(v_all), np.concatenate(drag_all)
    return {
        "effort_free": round(float(np.median(effort)), 3),
        "free_speed_radps": round(float(np.median(speed)), 3),
        "servo_slope": round(float(np.median(slope)), 2),
        "wheel_radius_m": round(float(np.median(radius)), 4),
        "drag_n_per_mps": round(float(-np.sum(dr * v) / np.sum(v * v)), 2),
    }


def evaluate(trials: list[dict[str, Any]], params: ForceObserverParams) -> dict[str, Any]:
    """Median window correlation, relative error and mean-push ratio over the trials
    with contact."""
    qp = ForceQualityParams()
    corr, rel, ratio = [], [], []
    for d in trials:
        if d["t_contact"] is None:
            continue
        est = estimate_force(d["trace"], params)
        q = window_quality(est, d["f_true"], d["trace"].t, d["t_contact"], d["t_cleared"], qp)
        corr.append(q.corr_smoothed)
        rel.append(q.mean_force_rel_error)
        if q.mean_force_rel_error is not None and q.mean_force_est_n is not None:
            first = (d["trace"].t >= d["t_contact"]) & (d["trace"].t < d["t_contact"] + 2.0)
            ratio.append(q.mean_force_est_n / float(np.mean(d["f_true"][first])))
    c = float(np.median([x for x in corr if x is not None]))
    r = float(np.median([x for x in rel if x is not None]))
    return {"corr": c, "rel": r, "ratio": float(np.median(ratio)), "obj": c - r}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=Path, default=TRIALS)
    args = ap.parse_args(argv)
    train, val = load("train", args.trials), load("val", args.trials)
    cal = calibrate(train)
    base = replace(ForceObserverParams(), **cal)
    for _ in range(2):  # the lever: mean-push ratio to 1 on training
        ratio = evaluate(train, base)["ratio"]
        base = replace(base, lever_m=round(base.lever_m * ratio, 4))
    grid = []
    for a, fz, acc, ls in itertools.product(SERVO_WEIGHT, FREEZE_N, USE_ACCEL, LEARN_S):
        cand = {"servo_weight": a, "freeze_n": fz, "use_accel": acc, "learn_s": ls}
        grid.append({**cand, **evaluate(train, replace(base, **cand))})
    grid.sort(key=lambda g: -g["obj"])
    chosen = []
    for g in grid[:3]:
        cand = {k: g[k] for k in ("servo_weight", "freeze_n", "use_accel", "learn_s")}
        v = evaluate(val, replace(base, **cand))
        chosen.append({**g, **{f"val_{k}": x for k, x in v.items()}})
    best = max(chosen, key=lambda c: c["val_obj"])
    out = {"calibration": cal, "lever_m": base.lever_m, "grid": grid, "validation": chosen}
    print(json.dumps({**out, "chosen": best}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
