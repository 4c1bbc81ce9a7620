"""Synthetic wheel traces with a known push, and a paddysim trial file of one (the force
observer's and the scorer's tests)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from detector.estimation.force_observer import ForceObserverParams
from detector.estimation.synthetic import collision_trace
from detector.wheels import WheelChannels

PARAMS = ForceObserverParams()
PUSH_AT_S = 14.0  # s
DURATION_S = 30.0  # s, motor on 2-28 s
PUSHING_S = (PUSH_AT_S + 1.0, 27.0)  # s, the settled push (the 1 s average has filled)


def pushed_trace(
    rng: np.random.Generator,
    push_n: float,
    current_offset: float = 0.0,
    scatter_nm: float = 0.05,
    noise_nm: float = 0.05,
    free_offset_nm: float = 0.1,
):
    """A synthetic trace whose wheels follow a velocity servo (the observer's own law,
    with a free-driving torque ``free_offset_nm`` off its prior and lobe-impact scatter of
    ``scatter_nm`` in torque and speed together): from ``PUSH_AT_S`` a constant push of
    ``push_n`` adds ``push_n * lever / 2`` to each wheel's torque and slows it by that
    torque over the servo's slope; current noise ``noise_nm``; ``current_offset`` N m
    added to both currents."""
    base = collision_trace(rng, t_c=None, duration=DURATION_S, motor_on=(2.0, 28.0)).trace
    t, on = base.t, base.motor > 0.5
    n = t.size
    tau_free = PARAMS.effort_free + free_offset_nm
    load = np.where(t >= PUSH_AT_S, 0.5 * push_n * PARAMS.lever_m, 0.0)
    scatter = rng.normal(0.0, scatter_nm, size=(n, 2))  # lobe impacts
    tau = tau_free + load[:, None] + scatter
    speed = PARAMS.free_speed_radps + (tau - tau_free) / PARAMS.servo_slope
    effort = tau + current_offset + rng.normal(0.0, noise_nm, size=(n, 2))
    speed = np.where(on[:, None], speed, 0.0)
    effort = np.where(on[:, None], effort, 0.0)
    angle = np.cumsum(speed * base.dt, axis=0)
    return replace(base, wheels=WheelChannels(position=angle, velocity=speed, effort=effort))


def write_pushed_trial(
    path, rng: np.random.Generator, push_n: float = 5.0, free_offset_nm: float = 0.1
) -> None:
    """:func:`pushed_trace` as a paddysim trial MCAP: contact at ``PUSH_AT_S``, the true
    ridge force ``push_n`` against the heading (+X, level) from then on, the robot's mass
    3.45 kg in the metadata."""
    from paddysim.physics.ground_truth import GroundTruthSeries
    from paddysim.trial.mcap_file import write_trial_mcap
    from paddysim.trial.results import TrialResult, TrialSummary

    imu = pushed_trace(rng, push_n, free_offset_nm=free_offset_nm)
    t = np.arange(0.0, imu.t[-1], 1.0 / 60.0)
    m = t.size
    z3, z1 = np.zeros((m, 3)), np.zeros(m)
    push = np.where(t >= PUSH_AT_S, push_n, 0.0)
    force = np.column_stack([-push, z1, z1])
    gt = GroundTruthSeries(
        t=t,
        pos=z3,
        quat=np.tile([1.0, 0.0, 0.0, 0.0], (m, 1)),
        linvel=z3,
        angvel=z3,
        ridge_force=force,
        ridge_normal=push,
        buoyancy=z3,
        drag=z3,
        wheel_load=np.zeros((m, 2)),
        motor=z1,
    )
    summary = TrialSummary(height_mm=50.0, seed=0, t_contact_s=PUSH_AT_S, file=str(path))
    parameters = {"scene": {"robot": {"mass": 3.45}}}
    write_trial_mcap(
        path, TrialResult(imu=imu, ground_truth=gt, summary=summary, parameters=parameters)
    )
