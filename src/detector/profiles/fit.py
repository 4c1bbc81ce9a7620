"""Fit a detector profile to a user's robot from its own recordings (``paddysim fit-profile``).

Each recording must hold a **stationary stretch** (the motor off before it starts, at
least ``FitOptions.min_stationary_s`` after leaving out ``FitOptions.margin_s`` before the
start) followed by **free driving** (no obstacle) with a known motor command.  Fitted:

1. sensor (:class:`detector.estimation.sensor_correction.SensorCorrection`), from the stationary
   stretches: the rotation that levels the mean specific force (the IMU's mounting tilt),
   the gyro bias, and the magnitude of gravity as the accelerometer reads it (both
   models' ``g``); the accel and gyro noise at rest are reported;
2. drive and pitch response, from the free driving (after the correction): the
   gyro-aided estimator's model (``model``: ``tau``, ``b``, ``c``, ``alpha_z``,
   ``omega_p``, ``zeta_p`` and the noise intensities, by maximum likelihood,
   :func:`detector.estimation.identify.identify`, as ``experiments/tune_detector.py`` identifies the
   simulated robot) and the robot part of the paper filter's model (``paper_filter.model``:
   ``tau``, ``b``, ``c``, ``omega_p``, ``zeta_p``; its noise settings, the rule's operating
   point, are kept);
3. wheel constants, with wheel channels: the free wheel speed (rad/s: the motor's speed
   through its gear) and effort (N m) while driving, the stranded-now rule's
   ``free_speed`` / ``free_effort`` and the speed-aided EKF's ``effort_free`` and
   ``free_speed_mps`` (the base profile's wheel radius times the free wheel speed).  The
   wheel radius itself is not fitted: the IMU and the encoders alone do not fix it (the
   accelerometers do not observe the speed; the drive model's ``b / c`` is not
   identifiable), it needs a measured distance or speed.

What cannot be fitted from the recordings given (no stationary stretch, no wheel
channels, too little driving) is kept from the base profile and listed in the report.
The decision thresholds, the logistic classifier and the risk models are kept (they
need labelled collisions, not free driving).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from detector.estimation.identify import identify
from detector.estimation.sensor_correction import SensorCorrection, levelling_rotation
from detector.profiles import Profile
from detector.trace import MOTOR_ON_LEVEL, ImuTrace

#: The gyro-aided model's fitted fields (those experiments/tune_detector.py fits).
MODEL_FIT = (
    "tau",
    "b",
    "c",
    "alpha_z",
    "omega_p",
    "zeta_p",
    "q_a",
    "q_z",
    "q_theta",
    "r_accel",
    "r_gyro",
)
#: The paper filter's robot fields (its noise settings stay: the rule was tuned on them).
PAPER_FILTER_FIT = ("tau", "b", "c", "omega_p", "zeta_p")


@dataclass(frozen=True, kw_only=True)
class FitOptions:
    """What a recording must hold for each part of the fit."""

    start_skip_s: float = 0.5  # s left out at the start (the robot settling on the bed)
    margin_s: float = 0.5  # s left out before the motor starts (the command's latency)
    min_stationary_s: float = 1.0  # s of stationary samples needed per recording
    min_driving_s: float = 8.0  # s of driving needed in all (a few pitching cycles)
    settle_s: float = 2.0  # s after the motor starts before the wheels run free
    max_iter: int = 60  # optimiser iterations per identification


@dataclass(frozen=True, kw_only=True)
class FitReport:
    """The fitted profile and what was (not) fitted."""

    profile: Profile
    fitted: dict[str, Any]
    not_fitted: list[str] = field(default_factory=list)


def _motor_on_index(trace: ImuTrace) -> int | None:
    on = np.flatnonzero(np.asarray(trace.motor) > MOTOR_ON_LEVEL)
    return int(on[0]) if on.size else None


def _stationary(trace: ImuTrace, opts: FitOptions) -> slice | None:
    k_on = _motor_on_index(trace)
    if k_on is None:
        return None
    start = round(opts.start_skip_s / trace.dt)
    stop = int(k_on - round(opts.margin_s / trace.dt))
    if (stop - start) * trace.dt < opts.min_stationary_s:
        return None
    return slice(start, stop)


def _sensor(traces: Sequence[ImuTrace], opts: FitOptions) -> tuple[SensorCorrection, dict] | str:
    rests = [(tr, s) for tr in traces if (s := _stationary(tr, opts)) is not None]
    if not rests:
        return (
            f"no recording has {opts.min_stationary_s:g} s with the motor off before it "
            "starts (give recordings that begin at rest)"
        )
    accel = np.concatenate([tr.accel[s] for tr, s in rests])
    gyro = np.concatenate([tr.gyro[s] for tr, s in rests])
    r = levelling_rotation(accel.mean(axis=0))
    gyro_bias = (gyro @ r.T).mean(axis=0)
    g = float(np.linalg.norm(accel.mean(axis=0)))
    tilt = math.degrees(math.acos(min(1.0, float(r[2, 2]))))
    stats = {
        "stationary_samples": int(accel.shape[0]),
        "recordings_at_rest": len(rests),
        "gravity_mps2": g,
        "tilt_deg": tilt,
        "gyro_bias_radps": [float(v) for v in gyro_bias],
        "accel_noise_std_mps2": [float(v) for v in accel.std(axis=0)],
        "gyro_noise_std_radps": [float(v) for v in gyro.std(axis=0)],
    }
    correction = SensorCorrection(
        rotation=tuple(float(v) for v in r.reshape(-1)),  # type: ignore[arg-type]
        gyro_bias=tuple(float(v) for v in gyro_bias),  # type: ignore[arg-type]
        provenance={"fitted_by": "paddysim fit-profile", **stats},
    )
    return correction, stats


def _driving(trace: ImuTrace) -> ImuTrace | None:
    """The trace from its start to the motor's stop (rest, start, free driving)."""
    on = np.flatnonzero(np.asarray(trace.motor) > MOTOR_ON_LEVEL)
    if on.size == 0:
        return None
    return trace.head(int(on[-1]) + 1)


def _wheels(traces: Sequence[ImuTrace], opts: FitOptions) -> dict[str, float] | str:
    speeds, efforts = [], []
    for tr in traces:
        if tr.wheels is None:
            continue
        k_on = _motor_on_index(tr)
        if k_on is None:
            continue
        on = np.asarray(tr.motor) > MOTOR_ON_LEVEL
        on[: k_on + round(opts.settle_s / tr.dt)] = False
        speeds.append(np.abs(tr.wheels.velocity[on]).mean(axis=1))
        efforts.append(np.abs(tr.wheels.effort[on]).mean(axis=1))
    if not speeds or sum(s.size for s in speeds) == 0:
        return "no recording has wheel channels while driving"
    speed = float(np.median(np.concatenate(speeds)))
    effort = float(np.median(np.concatenate(efforts)))
    if not speed > 0.0:
        return "the wheels do not turn while the motor is on"
    return {"free_speed_radps": speed, "free_effort_nm": effort}


def fit_profile(
    traces: Sequence[ImuTrace],
    base: Profile,
    *,
    name: str,
    options: FitOptions | None = None,
    sources: Sequence[str] = (),
) -> FitReport:
    """Fit ``base`` to the robot of ``traces`` (see the module docstring).

    Raises ValueError (one line) when nothing at all can be fitted: no trace with a motor
    command, or less driving than ``FitOptions.min_driving_s`` in all.
    """
    opts = options or FitOptions()
    if not traces:
        raise ValueError("fit-profile needs at least one recording")
    missing = [tr.source for tr in traces if tr.motor is None]
    if missing:
        raise ValueError(f"{missing[0]}: no motor command (give --motor-topic or --motor-on)")
    fitted: dict[str, Any] = {}
    not_fitted: list[str] = []
    sensor = _sensor(traces, opts)
    profile = replace(base, name=name)
    if isinstance(sensor, str):
        not_fitted.append(f"sensor tilt, gyro bias and gravity: {sensor}")
        corrected = list(traces)
    else:
        correction, stats = sensor
        fitted["sensor"] = stats
        corrected = [correction.apply(tr) for tr in traces]
        g = stats["gravity_mps2"]
        profile = replace(
            profile,
            sensor=correction,
            model=replace(profile.model, g=g),
            paper_filter=replace(
                profile.paper_filter, model=replace(profile.paper_filter.model, g=g)
            ),
        )
    driving = [d for tr in corrected if (d := _driving(tr)) is not None]
    on_s = sum(float(np.count_nonzero(d.motor > MOTOR_ON_LEVEL)) * d.dt for d in driving)
    if on_s < opts.min_driving_s:
        raise ValueError(
            f"{on_s:.1f} s of driving in all; the drive response needs at least "
            f"{opts.min_driving_s:g} s of free driving with the motor on"
        )
    ident = identify(
        driving,
        initial=profile.model,
        fit=MODEL_FIT,
        use_gyro=profile.use_gyro,
        max_iter=opts.max_iter,
    )
    paper = identify(
        driving,
        initial=profile.paper_filter.model,
        fit=PAPER_FILTER_FIT,
        use_gyro=False,
        max_iter=opts.max_iter,
    )
    fitted["model"] = {n: getattr(ident.params, n) for n in MODEL_FIT}
    fitted["model_fit"] = {
        "nis_mean": ident.nis_mean,
        "cost_per_sample": [ident.initial_cost, ident.final_cost],
        "converged": ident.success,
    }
    fitted["paper_filter.model"] = {n: getattr(paper.params, n) for n in PAPER_FILTER_FIT}
    fitted["paper_filter_fit"] = {
        "cost_per_sample": [paper.initial_cost, paper.final_cost],
        "converged": paper.success,
    }
    profile = replace(
        profile,
        model=ident.params,
        paper_filter=replace(profile.paper_filter, model=paper.params),
    )
    wheels = _wheels(corrected, opts)
    if isinstance(wheels, str):
        not_fitted.append(f"wheel radius, free wheel speed and effort: {wheels}")
    else:
        radius = profile.speed_aid.wheel_radius_m if profile.speed_aid is not None else None
        free_mps = None if radius is None else radius * wheels["free_speed_radps"]
        fitted["wheels"] = {**wheels, "free_speed_mps": free_mps}
        not_fitted.append(
            "wheel radius: needs a measured distance or speed (kept from the base profile"
            + ("" if radius is None else f", {radius * 1e3:.1f} mm")
            + "; edit speed_aid.wheel_radius_m)"
        )
        if profile.stranded is not None:
            profile = replace(
                profile,
                stranded=replace(
                    profile.stranded,
                    free_speed=wheels["free_speed_radps"],
                    free_effort=wheels["free_effort_nm"],
                ),
            )
        if profile.speed_aid is not None:
            profile = replace(
                profile,
                speed_aid=replace(
                    profile.speed_aid,
                    free_speed_mps=free_mps,
                    effort_free=wheels["free_effort_nm"],
                ),
            )
    not_fitted.append(
        "gear ratio: not a profile parameter (wheel angles and speeds are read at the wheel)"
    )
    not_fitted.append(
        "decision thresholds, logistic classifier, risk models: kept from the base profile "
        "(they need labelled collisions; score the fitted profile with paddysim score --labels)"
    )
    provenance = {
        "method": "paddysim fit-profile (stationary stretch + free driving, "
        "maximum-likelihood identification)",
        "base_profile": base.name,
        "base_provenance_method": base.provenance.get("method"),
        "recordings": list(sources),
        "fitted": fitted,
        "not_fitted": not_fitted,
    }
    return FitReport(
        profile=replace(profile, provenance=provenance), fitted=fitted, not_fitted=not_fitted
    )
