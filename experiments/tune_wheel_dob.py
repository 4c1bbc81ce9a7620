"""Tune the wheel disturbance observer ("wheel-dob", ``detector.decision.wheel_dob``).

1. Simulate (or reuse) the force round's trials (``paddysim.studies.force_trials``:
   training 14900-14921 / 19900-19921, validation 24900-24921 / 29900-29921, drawn
   run-ups, 0 and 30-60 mm, nominal / perturbed) as MCAP files, read back as
   ``paddysim score`` reads them.
2. Calibrate on training: the free-running effort per wheel (median over free driving:
   motor on > 1 s, before contact) and the free-driving spread of the smoothed residual
   (the median of the observer's own sigma at contact or motor stop).
3. Grid on training: k_sigma x smooth_s x refractory_s x learn_s x guard_s; objective
   detection rate minus
   false alarms per trial (the scorer's rules, ``paddysim.evaluation.metrics``); the best
   three go to validation, where the best objective is chosen.
Prints the grid and the choice as JSON (the profile's ``wheel_dob`` section records it).

    python experiments/tune_wheel_dob.py [--trials DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.decision import run_online
from detector.decision.wheel_dob import OnlineWheelDob, WheelDobParams
from detector.io import ReadOptions, read_trace
from paddysim.evaluation.metrics import ScoringParams, aggregate, score_trial
from paddysim.studies.force_trials import simulate_split
from paddysim.trial.record import TrialRecord

REPO = Path(__file__).resolve().parents[1]
TRIALS = REPO / "experiments" / "results" / "force_observer" / "trials"
K_SIGMA = (2.5, 3.0, 3.5, 4.0, 5.0)
SMOOTH_S = (0.5, 1.0, 1.5)
REFRACTORY_S = (30.0,)  # one alarm per motor run (3 s: more false alarms in every round)
LEARN_S = (0.0, 1.0, 2.0)
GUARD_S = (1.0, 2.0, 3.0)
FREE_AFTER_START_S = 1.0  # s, free driving starts this long after motor start


def load(split: str, trials: Path) -> list[dict[str, Any]]:
    """The split's trials: trace (as a recording is read) and ground-truth outcome."""
    out = []
    for path in simulate_split(split, trials):
        rec = TrialRecord.from_file(path, ground_truth=False)
        out.append(
            {
                "name": path.stem,
                "trace": read_trace(path, "mcap", ReadOptions()),
                "t_contact": rec.t_contact_s,
                "height": rec.height_mm,
                "drive_s": rec.drive_s,
                "stranded": rec.stranded,
            }
        )
    return out


def calibrate(trials: list[dict[str, Any]]) -> tuple[float, float]:
    """(free-running effort per wheel N m, free-driving sigma N m) over training."""
    sigma, effort = [], []
    for d in trials:
        tr = d["trace"]
        on = np.flatnonzero(tr.motor > 0.5)
        end = d["t_contact"] if d["t_contact"] is not None else tr.t[on[-1]]
        free = (tr.motor > 0.5) & (tr.t >= tr.t[on[0]] + FREE_AFTER_START_S) & (tr.t < end)
        if np.count_nonzero(free) < 40:
            continue
        effort.append(float(tr.wheels.effort[free].mean()))
        dob = OnlineWheelDob(tr.dt, WheelDobParams(k_sigma=1e6))
        for k in np.flatnonzero(tr.t < end):
            dob.push(tr.t[k], tr.accel[k], tr.gyro[k], tr.motor[k], tr.wheels.sample(k))
        sigma.append(dob.sigma())
    return float(np.median(effort)), float(np.median(sigma))


def evaluate(trials: list[dict[str, Any]], params: WheelDobParams) -> dict[str, Any]:
    """Detection rate, false alarms per trial and latency of ``params`` on ``trials``."""
    sp = ScoringParams()
    rows = []
    for d in trials:
        dets = run_online(OnlineWheelDob(d["trace"].dt, params), d["trace"])
        rows.append(
            score_trial(
                d["name"], d["height"], d["t_contact"], dets, sp,
                drive_s=d["drive_s"], stranded=d["stranded"],
            )
        )  # fmt: skip
    a = aggregate("wheel-dob", "-", "online", rows)
    return {
        "det": a.detection_rate,
        "fa": a.false_alarms_per_trial,
        "lat": a.latency_median_s,
        "obj": (a.detection_rate or 0.0) - a.false_alarms_per_trial,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=Path, default=TRIALS)
    args = ap.parse_args(argv)
    train, val = load("train", args.trials), load("val", args.trials)
    effort_free, sigma_free = calibrate(train)
    base = WheelDobParams(effort_free=round(effort_free, 3), sigma_free=round(sigma_free, 2))
    grid = []
    grid_axes = (K_SIGMA, SMOOTH_S, REFRACTORY_S, LEARN_S, GUARD_S)
    for k, sm, ref, ls, gs in itertools.product(*grid_axes):
        cand = {"k_sigma": k, "smooth_s": sm, "refractory_s": ref, "learn_s": ls, "guard_s": gs}
        grid.append({**cand, **evaluate(train, replace(base, **cand))})
    grid.sort(key=lambda g: -g["obj"])
    chosen = []
    for g in grid[:3]:
        cand = {
            key: g[key] for key in ("k_sigma", "smooth_s", "refractory_s", "learn_s", "guard_s")
        }
        v = evaluate(val, replace(base, **cand))
        chosen.append({**g, **{f"val_{key}": value for key, value in v.items()}})
    best = max(chosen, key=lambda c: c["val_obj"])
    print(
        json.dumps(
            {
                "effort_free": base.effort_free,
                "sigma_free": base.sigma_free,
                "train_grid": grid,
                "validation": chosen,
                "chosen": best,
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
