"""The run-up: the distance from the robot's front to the ridge's near face, per trial.

With one fixed run-up (the paper's 0.30 m) the contact comes 3.1-3.5 s after motor start in
every trial, so a "detector" that only waits that long after motor start scores like a
sensor (docs/detector.md "The clock (`clock`): the negative control every method must
beat").  Trials that score a detector therefore draw the run-up per trial,
uniformly within ``Randomization.run_up_range`` (default
:data:`paddysim.physics.params.RUN_UP_RANGE_M`, 0.10-0.80 m).

Seeds: the draw comes from ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(RUN_UP_STREAM,)))``, a stream of its own beside the simulator's scene (spawn
key 0) and IMU (1) streams and the perturbation stream (2), so a seed's other draws are the
same whether or not its run-up is drawn, and a trial whose run-up is not drawn is
bit-identical to one simulated before the run-up existed.

Schedule: a run-up longer than the paper's takes longer to drive.  With
``TrialConfig.stretch_schedule`` (the default) the motor-off time and the trial's end move
by ``(run_up - 0.30 m) / DRIVE_SPEED_MPS``, so every trial drives about as long after
contact as the paper's layout does (18 s of motor-on time, contact about 3.3 s after motor
start); at the paper's run-up nothing moves.  Units: SI (m, s).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from paddysim.physics.params import (
    DRIVE_SPEED_MPS,
    PAPER_RUN_UP_M,
    RUN_UP_RANGE_M,
    check_run_up_range,
)
from paddysim.physics.trial_config import TrialConfig

#: Spawn key of the run-up stream (scene 0, IMU 1, perturbation 2).
RUN_UP_STREAM = 3
#: The run-up bands of the held-out tables, m: thirds of ``RUN_UP_RANGE_M``.
RUN_UP_BANDS_M: dict[str, tuple[float, float]] = {
    name: (
        RUN_UP_RANGE_M[0] + k * (RUN_UP_RANGE_M[1] - RUN_UP_RANGE_M[0]) / 3,
        RUN_UP_RANGE_M[0] + (k + 1) * (RUN_UP_RANGE_M[1] - RUN_UP_RANGE_M[0]) / 3,
    )
    for k, name in enumerate(("short", "medium", "long"))
}


def run_up_band(run_up_m: float) -> str:
    """The name of the :data:`RUN_UP_BANDS_M` band holding ``run_up_m`` (m); ValueError
    outside the range."""
    for name, (lo, hi) in RUN_UP_BANDS_M.items():
        if lo <= run_up_m <= hi:
            return name
    raise ValueError(f"run-up {run_up_m} m is outside every band")


def draw_run_up(run_up_range: tuple[float, float], seed: int) -> float:
    """The run-up of the trial with ``seed``, m: uniform in ``run_up_range`` (m) from the
    run-up stream (a degenerate range gives its value without a draw)."""
    lo, hi = check_run_up_range(run_up_range)
    if lo == hi:
        return lo
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(RUN_UP_STREAM,)))
    return uniform_run_up((lo, hi), rng)


def uniform_run_up(run_up_range: tuple[float, float], rng: np.random.Generator) -> float:
    """A run-up uniform in ``run_up_range`` (m), drawn from ``rng``: one ``rng.uniform``,
    also from a degenerate range (so that ``rng``'s later draws do not depend on the range;
    the env's episodes draw it from their ``np_random`` this way)."""
    lo, hi = check_run_up_range(run_up_range)
    return float(rng.uniform(lo, hi))


def drive_extension_s(run_up_m: float) -> float:
    """Extra motor-on time, s, of a run-up of ``run_up_m`` (m) over the paper's 0.30 m at
    the nominal drive speed (negative for a shorter run-up)."""
    return (run_up_m - PAPER_RUN_UP_M) / DRIVE_SPEED_MPS


def with_run_up(config: TrialConfig, run_up_m: float) -> TrialConfig:
    """``config`` with its ridge ``run_up_m`` (m) ahead of the robot and the run-up draw
    switched off; with ``stretch_schedule`` the motor-off time and the trial's end move by
    :func:`drive_extension_s`."""
    if not (math.isfinite(run_up_m) and run_up_m >= 0.0):
        raise ValueError(f"run-up must be a finite number >= 0 m, got {run_up_m!r}")
    ridge = replace(config.scene.ridge, run_up=float(run_up_m))
    out = replace(
        config,
        scene=replace(config.scene, ridge=ridge),
        randomization=replace(config.randomization, run_up_range=None),
    )
    if config.stretch_schedule and run_up_m != PAPER_RUN_UP_M:
        shift = drive_extension_s(run_up_m)
        out = replace(
            out, motor_off_s=config.motor_off_s + shift, duration_s=config.duration_s + shift
        )
    return out


def resolve_run_up(config: TrialConfig, seed: int) -> TrialConfig:
    """The configuration with the trial's run-up fixed: drawn when
    ``config.randomization.run_up_range`` is set, else ``config`` unchanged."""
    run_up_range = config.randomization.run_up_range
    if run_up_range is None:
        return config
    return with_run_up(config, draw_run_up(run_up_range, seed))
