"""The simulator reproduces the paper's outcomes (issue 4 calibration; docs/calibration.md).

The default test runs two short trials at the extremes (a 40 mm ridge is crossed, a 60 mm
ridge strands the robot with its wheels unloaded); the slow test runs the paper preset with
the sweep's own trial seeds and asserts every band of the issue.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import pytest

from paddysim.evaluation.visibility import collision_visibility
from paddysim.physics.trial_config import TrialConfig
from paddysim.sweep.plan import spec_from_options, trial_seed
from paddysim.sweep.run import runner_config
from paddysim.trial.run import run_trial

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does


def _pitch_nose_up(quat: np.ndarray) -> np.ndarray:
    """Nose-up pitch (rad) of base_link from (w, x, y, z) quaternions (REP-103: -theta_y)."""
    w, x, y, z = quat.T
    return -np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class _Row:
    height_mm: float
    stranded: bool
    cleared: bool
    t_contact: float | None
    speed: float
    ratios: tuple[float, ...] | None


def _run(job: tuple[float, int, float]) -> _Row:
    height_mm, seed, duration = job
    config = TrialConfig(height_m=height_mm / 1e3, duration_s=duration)
    r = run_trial(config, seed)
    s = r.summary
    vis = collision_visibility(r.imu, s.t_contact_s)
    return _Row(
        height_mm=height_mm,
        stranded=s.stranded,
        cleared=s.cleared,
        t_contact=s.t_contact_s,
        speed=s.mean_speed_before_contact_mps,
        ratios=None if vis is None else vis.ratios,
    )


# -- the cheap guard (default suite) ---------------------------------------------------


@pytest.fixture(scope="module")
def extremes():
    """A 40 mm and a 60 mm trial with the paper-preset seeds of trial 1, motor 2-12 s."""
    out = {}
    for h in (40.0, 60.0):
        config = TrialConfig(height_m=h / 1e3, duration_s=12.0, motor_off_s=12.0)
        out[h] = run_trial(config, trial_seed(0, h, 1))
    return out


def test_40mm_ridge_is_crossed(extremes) -> None:
    s = extremes[40.0].summary
    assert s.t_contact_s is not None
    assert s.cleared and not s.stranded
    assert 0.080 <= s.mean_speed_before_contact_mps <= 0.120


def test_60mm_ridge_strands_by_riding_up(extremes) -> None:
    """Stranded with the nose lifted and the wheels mostly unloaded: high-centred.

    With the box floats and 20 mm cells the lobes still strike the bed now and then under a
    high-centred robot: the wheels carry 0.21-0.39 of their free-driving load over the last
    2 s (trials 1-3 of sweep seed 0, 12 s and 24 s trials, measured), against
    1.0 while driving; a robot bulldozing or climbing loads them fully.  Half the free
    load separates the two."""
    r = extremes[60.0]
    s, gt = r.summary, r.ground_truth
    assert s.t_contact_s is not None
    assert s.stranded and not s.cleared
    late = gt.t > 10.0
    free = gt.t < 4.0  # driving before the ridge (motor on at 2 s)
    assert gt.wheel_load[late].sum(axis=1).mean() < 0.5 * gt.wheel_load[free].sum(axis=1).mean()
    assert _pitch_nose_up(gt.quat[late]).mean() > 0.05  # rad: the body rode up onto the ridge


def test_visibility_measure_picks_the_changing_axis() -> None:
    """collision_visibility: a level step on one axis only is attributed to that axis."""
    from detector.trace import ImuTrace

    rng = np.random.default_rng(0)
    n, dt = 360, 0.05
    t = np.arange(n) * dt
    accel = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 9.81)])
    accel += 0.3 * np.sin(2 * np.pi * 1.3 * t)[:, None]  # pitching on every axis
    gyro = 0.2 * np.sin(2 * np.pi * 1.3 * t)[:, None] * np.ones((1, 3))
    accel += 0.01 * rng.standard_normal(accel.shape)
    motor = ((t >= 2.0) & (t < 14.0)).astype(float)
    for axis, column in ((0, 0), (1, 2)):
        a = accel.copy()
        a[t >= 6.0, column] += 1.0  # a step of the level at t_c = 6 s
        trace = ImuTrace(t=t, accel=a, gyro=gyro, motor=motor)
        vis = collision_visibility(trace, 6.0)
        assert int(np.argmax(vis.ratios)) == axis
        assert vis.x_dominant == (axis == 0)
    assert collision_visibility(ImuTrace(t=t, accel=accel, gyro=gyro, motor=motor), None) is None


# -- the full calibration (slow) -------------------------------------------------------


@pytest.fixture(scope="module")
def paper_preset():
    spec = spec_from_options(
        preset="paper", heights_mm=None, trials=None, seed=0, orientation="across", duration_s=None
    )
    jobs = [(p.height_mm, p.seed, runner_config(p).duration_s) for p in spec.plans()]
    with ProcessPoolExecutor(2) as ex:
        return list(ex.map(_run, jobs))


def test_paper_preset_outcome_bands(paper_preset) -> None:  # default run (issue 10 item 3)
    """Issue 4: <=40 mm never strands; 50 mm 1-4 of 5; 55 mm >= 3; 60 mm >= 4 of 5."""
    by_height: dict[float, list[_Row]] = {}
    for r in paper_preset:
        by_height.setdefault(r.height_mm, []).append(r)
    assert {h: len(v) for h, v in by_height.items()} == {
        0.0: 3,
        30.0: 5,
        40.0: 5,
        50.0: 5,
        55.0: 5,
        60.0: 5,
    }
    stranded = {h: sum(r.stranded for r in v) for h, v in by_height.items()}
    assert stranded[0.0] == stranded[30.0] == stranded[40.0] == 0
    assert all(r.cleared for h in (30.0, 40.0) for r in by_height[h])
    assert 1 <= stranded[50.0] <= 4
    assert stranded[55.0] >= 3
    assert stranded[60.0] >= 4
    # issue 20: outcomes as binary as the paper's, at most 1 of the 25 trials at 30-60 mm
    # neither stranded nor cleared at the end (measured: 0 on this and three other seeds)
    undecided = [r for r in paper_preset if r.height_mm > 0 and not (r.stranded or r.cleared)]
    assert len(undecided) <= 1, undecided


@pytest.mark.slow
def test_paper_preset_speed_and_x_visibility(paper_preset) -> None:
    """80-120 mm/s before contact; the collision changes X' more than Z' and the gyro axes."""
    for r in paper_preset:
        assert 0.080 <= r.speed <= 0.120, r
    ratios = np.array([r.ratios for r in paper_preset if r.ratios is not None])
    assert ratios.shape[0] == 25  # every trial with a ridge touched it
    mean = ratios.mean(axis=0)
    assert np.all(mean[0] > mean[1:]), mean
    # and in most single trials, not just on average
    assert np.mean([all(row[0] > row[1:]) for row in ratios]) >= 0.7


def test_run_helper_uses_the_sweep_config() -> None:
    """The slow tests' trials are the sweep's: same duration and default parameters."""
    spec = spec_from_options(
        preset="paper", heights_mm=None, trials=None, seed=0, orientation="across", duration_s=None
    )
    plan = spec.plans()[0]
    config = runner_config(plan)
    assert plan.duration_s is None  # the full schedule, not stretched in the paper's layout
    assert config == TrialConfig(height_m=plan.height_m)
