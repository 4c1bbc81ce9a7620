"""Tuning the baselines: one threshold per threshold baseline and the clock's delay, on the
training trials."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from detector.decision.baselines import (
    AccelThresholdParams,
    BetaThresholdParams,
    ClockParams,
    CusumParams,
    motor_start_s,
)
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from paddysim.studies.tuning.scoring import objective, run_method, score
from paddysim.trial.record import TrialRecord


def tune_baselines(profile: Profile, train: Sequence[TrialRecord]) -> Profile:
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


def tune_clock(profile: Profile, train: Sequence[TrialRecord]) -> Profile:
    """The clock's delay: the median of (contact - motor start), s, over the training trials
    with contact (motor start: the first sample of the trace with the motor on).

    Raises:
        ValueError: no training trial has a contact.
    """
    delays, seeds = [], []
    for tr in train:
        t_on = motor_start_s(tr.imu.t, tr.imu.motor)
        if tr.t_contact_s is not None and t_on is not None:
            delays.append(tr.t_contact_s - t_on)
            seeds.append(tr.seed)
    if not delays:
        raise ValueError("no training trial has a contact: the clock's delay is undefined")
    delay = round(float(np.median(delays)), 3)
    runs = seed_runs(sorted(seeds))
    note = (
        f"median contact delay after motor start of {len(delays)} training trials with "
        f"contact, seeds {runs} (experiments/tune_detector.py tune_clock)"
    )
    print(f"  clock: delay {delay:.3f} s ({note})")
    return replace(profile, clock=ClockParams(delay_s=delay, provenance=note))


def seed_runs(seeds: Sequence[int]) -> str:
    """Sorted seeds as runs of consecutive ones: "11006-11035, 16006-16035"."""
    runs: list[list[int]] = []
    for s in seeds:
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    return ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in runs)
