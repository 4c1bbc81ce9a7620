"""Run one trial with the paper's motor profile and write it to MCAP.

``run_trial`` drives a :class:`~paddysim.physics.simulator.Simulator` with u_m(t) on both wheels
(motor off, on at ``motor_on_s``, off at ``motor_off_s``) and returns the IMU trace, the
ground truth and the outcome.  ``simulate_to_file`` also writes the MCAP file atomically
and turns a diverging simulation into a failed summary instead of an exception.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from paddysim import __version__
from paddysim.errors import SimulationDiverged
from paddysim.physics.perturbation import Perturbation, effective_config
from paddysim.physics.runup import resolve_run_up
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.outcome import Outcome, OutcomeParams, trial_outcome
from paddysim.trial.results import TrialResult, TrialSummary

#: Ground truth is recorded every block (60 Hz); files keep every ``GT_FILE_DECIMATE``-th row.
GT_FILE_DECIMATE = 1


def drive_trial(
    config: TrialConfig,
    seed: int,
    on_step: Callable[[Simulator, int], None] | None = None,
) -> Simulator:
    """Build the simulator of ``config`` (as given: its run-up and perturbation already
    resolved, see :func:`run_trial`), reset it with ``seed`` and drive the motor schedule
    u_m(t) on both wheels to the trial's end; ``on_step(sim, k)`` is called after IMU
    sample k (k = 1 .. n - 1, t = k / rate s).  Returns the simulator (its trace, ground
    truth and wheel state)."""
    sim = Simulator(
        config.scene_params(),
        imu=config.imu,
        randomization=config.randomization,
        wheel_sensors=config.wheel_sensors,
    )
    sim.reset(seed)
    dt = 1.0 / config.imu.rate_hz
    for k in range(1, round(config.duration_s / dt)):
        u = config.motor_at(k * dt)
        sim.step(u, u)
        if on_step is not None:
            on_step(sim, k)
    return sim


def resolve_trial(config: TrialConfig, seed: int) -> tuple[TrialConfig, Perturbation | None]:
    """The configuration a trial really runs: the run-up drawn from ``seed`` when it is
    drawn, then the perturbed physics drawn from it (None: nominal physics)."""
    config = resolve_run_up(config, seed)
    return effective_config(config, seed)


def run_trial(config: TrialConfig, seed: int) -> TrialResult:
    """Simulate one trial; raises :class:`SimulationDiverged` when the physics blows up."""
    t_wall = time.perf_counter()
    config, perturbation = resolve_trial(config, seed)
    sim = drive_trial(config, seed)
    gt = sim.ground_truth()
    out = trial_outcome(gt, sim.scene.ridge, config.motor_on_s, config.motor_off_s, OutcomeParams())
    summary = trial_summary(config, seed, sim, out, perturbation, wall_s=0.0)
    return TrialResult(
        imu=sim.imu_trace(),
        ground_truth=gt if GT_FILE_DECIMATE == 1 else sim.ground_truth(decimate=GT_FILE_DECIMATE),
        summary=replace(summary, wall_s=time.perf_counter() - t_wall),
        parameters=trial_parameters(config, seed, sim, perturbation),
    )


def trial_summary(
    config: TrialConfig,
    seed: int,
    sim: Simulator,
    out: Outcome,
    perturbation: Perturbation | None,
    *,
    wall_s: float,
) -> TrialSummary:
    """The summary of a driven trial (its outcome, the ridge's deformation, its draws)."""
    dt = 1.0 / config.imu.rate_hz
    n = round(config.duration_s / dt)
    dz, dx = sim.ridge_deformation()
    deformation = float(np.max(np.abs(np.concatenate([dz, dx])))) if dz.size else 0.0
    volume = float(np.sum(np.abs(dz)) * sim.ridge.cell_area) if dz.size else 0.0
    drawn = None if perturbation is None else perturbation.to_dict()
    return TrialSummary(
        height_mm=config.height_m * 1e3,
        seed=seed,
        perturbation="" if drawn is None else json.dumps(drawn, sort_keys=True),
        run_up_mm=config.scene.ridge.run_up * 1e3,
        t_contact_s=out.t_contact,
        stranded=out.stranded,
        cleared=out.cleared,
        duration_s=n * dt,
        wall_s=wall_s,
        peak_ridge_force_n=out.peak_ridge_force,
        ridge_deformation_mm=deformation * 1e3,
        ridge_volume_displaced_cm3=volume * 1e6,
        mean_speed_before_contact_mps=out.mean_speed_before_contact,
    )


def trial_parameters(
    config: TrialConfig, seed: int, sim: Simulator, perturbation: Perturbation | None
) -> dict[str, Any]:
    """Every parameter of a driven trial as a plain dict (the trial file's metadata): the
    configuration, the seed and version, the ridge's layout and scale, the run-up, the
    perturbation drawn and the IMU's declared per-sample noise."""
    params = config.to_dict()
    params["seed"] = seed
    params["version"] = __version__
    params["ridge_layout"] = {
        "x_near_m": sim.scene.ridge.x_near,
        "x_far_m": sim.scene.ridge.x_far,
        "y_min_m": sim.scene.ridge.y_min,
        "y_max_m": sim.scene.ridge.y_max,
        "cells": sim.scene.n_cells,
    }
    params["ridge_scale"] = sim.ridge_scale
    params["run_up_m"] = config.scene.ridge.run_up  # front of the robot to the near face
    # the model errors drawn (None: nominal physics)
    params["perturbation"] = None if perturbation is None else perturbation.to_dict()
    noise = sim.imu.expected_noise_std()  # declared per-sample std (for the Imu covariances)
    params["imu"]["accel_noise_std"] = noise.accel
    params["imu"]["gyro_noise_std"] = noise.gyro
    return params


def simulate_to_file(config: TrialConfig, seed: int, path: str | Path) -> TrialSummary:
    """Run a trial and write it to ``path`` (MCAP, atomically).

    A diverging simulation gives a summary with ``status="failed"`` and the reason (no file
    is written); I/O errors propagate.
    """
    from paddysim.trial.mcap_file import write_trial_mcap

    t_wall = time.perf_counter()
    try:
        result = run_trial(config, seed)
    except SimulationDiverged as exc:
        return TrialSummary(
            height_mm=config.height_m * 1e3,
            seed=seed,
            status="failed",
            error=str(exc),
            duration_s=config.duration_s,
            wall_s=time.perf_counter() - t_wall,
        )
    summary = replace(result.summary, file=str(path))
    result = replace(result, summary=summary)
    write_trial_mcap(path, result)
    return replace(summary, wall_s=time.perf_counter() - t_wall)
