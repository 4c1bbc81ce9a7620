"""Calibrate and score the speed-aided EKF (``detector.estimation.speed_ekf``, issue 18 item 2).

1. Calibrate on the training trials of experiments/train_risk.py
   (``paddysim.studies.risk_trials``, e.g. 14750-14879 / 19750-19879): the effective
   rolling radius = median ground-truth body speed / median encoder wheel speed, the
   free-running effort = median effort and the free-running ground speed = radius x
   median wheel speed, over flat driving (motor on for > 1 s, > 0.5 s before the
   contact); then choose the speed noise and the slip gain on every third training trial
   at 30-60 mm (median correlation, the grid below).
2. Score on the risk studies' test block (34750-34849 / 39750-39849; trials with contact): per trial
   the Pearson correlation of ``m beta v`` with the true resisting ridge force
   (:func:`paddysim.evaluation.force_quality.force_quality`), for the gyro-aided EKF of the profile
   (no speed row) and the speed-aided one; median per physics.  References beside them:
   a constant force from the true contact while the motor is on (a "contact step" null:
   what knowing only *that* the robot touches gives) and the true force's own causal 1 s
   moving average (how far a smooth estimate can follow the lobe-impact spikes).  Writes
   experiments/results/speed_ekf/{table.md,result.json} and, unless --no-write-profile,
   the profile's ``speed_aid`` section.

    python experiments/score_speed_ekf.py [--cache DIR] [--no-write-profile]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.estimation.ekf import estimate
from detector.estimation.model import measurements_from_arrays
from detector.estimation.speed_ekf import SpeedAidParams, estimate_speed_aided
from detector.fileio import atomic_path
from detector.profiles import PROFILE_DIR, load_profile
from detector.trace import MOTOR_ON_LEVEL
from paddysim.evaluation.force_quality import force_quality
from paddysim.studies import risk_trials as tr
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import git_head

REPO = Path(__file__).resolve().parents[1]
OUT_DIR = REPO / "experiments" / "results" / "speed_ekf"
MASS_KG = 3.45  # kg, the robot's mass (paddysim.physics.params.RobotParams.mass)
R_SPEED_GRID = (0.01, 0.03)  # m/s, speed-row noise without slip
SLIP_GAIN_GRID = (0.0, 0.5, 3.0)  # m/s per N m of effort above free running
HEIGHTS_MM = (30.0, 60.0)  # the range of the force correlation


def gt_dict(trial: dict[str, Any]) -> dict[str, np.ndarray]:
    """The cached ground truth in the form of
    :func:`paddysim.evaluation.force_quality.resisting_force`."""
    gt = trial["gt"]
    t = np.asarray(gt["t"], dtype=float)
    return {
        "t": t,
        "quat": np.asarray(gt["quat"], dtype=float),
        "ridge_force": np.asarray(gt["ridge_force"], dtype=float),
        "ridge_force_t": t,
    }


def correlation(trial: dict[str, Any], states: np.ndarray) -> tuple[Any, Any]:
    """(zero-lag, best-lag) correlation of ``m beta v`` with the true resisting force."""
    imu = trial["imu"]
    q = force_quality(
        trial=str(trial["job"].seed),
        height_mm=trial["job"].height_mm,
        t=imu.t,
        states=states,
        mass_kg=MASS_KG,
        gt=gt_dict(trial),
        had_contact=True,
    )
    return q.corr, q.corr_at_lag


def references(trial: dict[str, Any]) -> tuple[float, float]:
    """(contact-step null, 1 s causal moving average of the truth) correlations."""
    from paddysim.evaluation.force_quality import resisting_force

    imu = trial["imu"]
    tf, f = resisting_force(gt_dict(trial))  # type: ignore[misc]
    f = np.interp(imu.t, tf, f, left=0.0, right=0.0)
    step = ((imu.t >= trial["t_contact_s"]) & (imu.motor > MOTOR_ON_LEVEL)).astype(float)
    n = max(1, round(1.0 / imu.dt))
    ma = np.convolve(f, np.ones(n) / n)[: imu.n]
    return float(np.corrcoef(step, f)[0, 1]), float(np.corrcoef(ma, f)[0, 1])


def _seeds(split: str) -> str:
    """The seed ranges of a risk split, nominal / perturbed (e.g. "14750-14879 / 19750-19879")."""
    seeds = [j.seed for j in tr.trial_jobs(split)]
    half = len(seeds) // 2
    nominal, perturbed = seeds[:half], seeds[half:]
    return f"{min(nominal)}-{max(nominal)} / {min(perturbed)}-{max(perturbed)}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=REPO / CACHE_DIR)
    ap.add_argument("--profile", default="paddysim")
    ap.add_argument("--no-write-profile", action="store_true")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR)
    args = ap.parse_args(argv)
    profile = load_profile(args.profile)
    train = tr.run_trials(tr.trial_jobs("train"), args.cache, 1, "train")
    radius, effort_free, wheel_speed = tr.flat_drive_calibration(train)
    aid = SpeedAidParams(
        wheel_radius_m=round(radius, 4),
        effort_free=round(effort_free, 3),
        free_speed_mps=round(radius * wheel_speed, 4),
    )
    print(f"calibrated: {aid}")
    lo, hi = HEIGHTS_MM
    tune = [t for t in train if t["t_contact_s"] is not None and lo <= t["job"].height_mm <= hi]
    tune = tune[::3]
    grid = []
    for r_speed in R_SPEED_GRID:
        for slip in SLIP_GAIN_GRID:
            cand = replace(aid, r_speed=r_speed, slip_gain=slip)
            c = [
                correlation(
                    t,
                    estimate_speed_aided(
                        t["imu"], profile.model, cand, use_gyro=profile.use_gyro
                    ).x,
                )[0]
                for t in tune
            ]
            med = float(np.median([x for x in c if x is not None]))
            grid.append({"r_speed": r_speed, "slip_gain": slip, "corr_median": med})
            print(f"  r_speed {r_speed} slip_gain {slip}: training median corr {med:.3f}")
    best = max(grid, key=lambda g: g["corr_median"])
    aid = replace(aid, r_speed=best["r_speed"], slip_gain=best["slip_gain"])
    print(f"chosen: {aid}")
    test = tr.run_trials(tr.trial_jobs("test"), args.cache, 1, "test")
    rows: list[dict[str, Any]] = []
    for t in test:
        if t["t_contact_s"] is None:
            continue
        imu = t["imu"]
        y = measurements_from_arrays(imu.accel, imu.gyro, use_gyro=profile.use_gyro)
        plain = estimate(y, imu.motor, imu.dt, profile.model, use_gyro=profile.use_gyro)
        aided = estimate_speed_aided(imu, profile.model, aid, use_gyro=profile.use_gyro)
        row: dict[str, Any] = {
            "height_mm": t["job"].height_mm,
            "perturbed": t["job"].perturbed,
            "stranded": t["stranded"],
        }
        for name, est in (("gyro_ekf", plain), ("speed_aided", aided)):
            row[name], row[name + "_at_lag"] = correlation(t, est.x)
        row["contact_step"], row["truth_ma_1s"] = references(t)
        rows.append(row)
    lines = [
        "| physics | heights mm | trials | gyro-aided EKF (no speed row) | speed-aided EKF | "
        "speed-aided at best lag (+-2 s) | null: contact step | reference: truth's 1 s "
        "moving average |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def med(sel: list[dict[str, Any]], key: str) -> float:
        vals = [r[key] for r in sel if r[key] is not None]
        return float(np.median(vals)) if vals else float("nan")

    summary: dict[str, Any] = {}
    for phys in ("nominal", "perturbed", "all"):
        sel = [r for r in rows if phys == "all" or r["perturbed"] == (phys == "perturbed")]
        keys = ("gyro_ekf", "speed_aided", "speed_aided_at_lag", "contact_step", "truth_ma_1s")
        summary[phys] = {k: med(sel, k) for k in keys}
        lines.append(
            f"| {phys} | 40-60 | {len(sel)} | "
            + " | ".join(f"{summary[phys][k]:.3f}" for k in keys)
            + " |"
        )
    md = "\n".join(lines) + "\n"
    print(md)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out_dir / "table.md") as tmp:
        tmp.write_text(md)
    with atomic_path(args.out_dir / "result.json") as tmp:
        doc = {"aid": aid.to_dict(), "grid": grid, "summary": summary, "trials": rows}
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    if not args.no_write_profile:
        aid = replace(
            aid,
            provenance={
                "script": "experiments/score_speed_ekf.py",
                "git_head": git_head(REPO),
                "calibration": f"training {_seeds('train')}, flat driving",
                "grid": grid,
                "heldout": {"seeds": _seeds("test"), **summary},
            },
        )
        path = PROFILE_DIR / f"{args.profile}.json"
        data = json.loads(path.read_text())
        data["speed_aid"] = aid.to_dict()
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        print(f"wrote the speed_aid section of {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
