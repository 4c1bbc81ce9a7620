"""Synthetic trial MCAPs (the detector tests' clear collisions) with paddysim ground truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from _synthetic import collision_trace
from detector.wheels import WheelChannels
from paddysim.physics.ground_truth import GroundTruthSeries
from paddysim.trial.mcap_file import write_trial_mcap
from paddysim.trial.results import TrialResult, TrialSummary


def write_synthetic_trial(
    path, rng, t_c: float | None, height_mm: float, *, wheels: bool = False
) -> None:
    """A synthetic trace with known contact time, written as a paddysim trial MCAP
    (``wheels``: with wheel channels, the wheels turning at 1.05 rad/s under 0.4 N m)."""
    syn = collision_trace(rng, t_c=t_c, beta_step=5.0)  # the detector tests' clear collision
    imu = syn.trace
    if wheels:
        n = imu.n
        speed = np.full((n, 2), 1.05)
        imu = replace(
            imu,
            wheels=WheelChannels(
                position=np.cumsum(speed, axis=0) * imu.dt,
                velocity=speed,
                effort=np.full((n, 2), 0.4) + 0.01 * rng.standard_normal((n, 2)),
            ),
        )
    m = 10
    t = np.linspace(0.0, imu.t[-1], m)
    z3, z1 = np.zeros((m, 3)), np.zeros(m)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (m, 1))
    gt = GroundTruthSeries(
        t=t,
        pos=z3,
        quat=quat,
        linvel=z3,
        angvel=z3,
        ridge_force=z3,
        ridge_normal=z1,
        buoyancy=z3,
        drag=z3,
        wheel_load=np.zeros((m, 2)),
        motor=z1,
    )
    summary = TrialSummary(height_mm=height_mm, seed=0, t_contact_s=t_c, file=str(path))
    write_trial_mcap(path, TrialResult(imu=imu, ground_truth=gt, summary=summary))


#: The scored set of the budget and plug-in tests: two clear collisions and one trial
#: without contact, (contact time s or None, height mm).
CLEAR_SET = ((8.0, 50.0), (7.0, 40.0), (None, 0.0))


def write_clear_set(directory, seed: int = 42) -> list[str]:
    """Write :data:`CLEAR_SET` as ``trial<k>.mcap`` into ``directory``; return the paths.

    With seed 42 both collisions are found by the synthetic profile (as in test_scoring).
    """
    rng = np.random.default_rng(seed)
    files = []
    for k, (t_c, h) in enumerate(CLEAR_SET):
        path = directory / f"trial{k}.mcap"
        write_synthetic_trial(path, rng, t_c, h)
        files.append(str(path))
    return files
