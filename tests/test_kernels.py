"""The compiled buoyancy and drag kernels give bit-identical forces to the numpy form."""

from __future__ import annotations

import numpy as np
import pytest

from paddysim.physics import kernels
from paddysim.physics.hydrodynamics import Hydrodynamics
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.run import run_trial

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not available")


def _pair(sim: Simulator, cfg: TrialConfig) -> tuple[Hydrodynamics, Hydrodynamics]:
    sc = sim.scene
    args = (sim.model, sc.displacing_geoms, sc.displacing_half_size, cfg.scene_params().water)
    g = float(-sim.model.opt.gravity[2])
    return (
        Hydrodynamics(*args, gravity=g, compiled=False),
        Hydrodynamics(*args, gravity=g, compiled=True),
    )


@needs_numba
@pytest.mark.parametrize("height_m", [0.0, 0.05])
def test_compiled_forces_equal_numpy_bit_for_bit(height_m: float) -> None:
    """On the states of a driven trial (afloat, climbing, on the ridge), every wrench and
    net force of the compiled path equals the numpy path's to the last bit."""
    cfg = TrialConfig(height_m=height_m, duration_s=9.0)
    sim = Simulator(cfg.scene_params(), imu=cfg.imu, randomization=cfg.randomization)
    numpy_form, compiled = _pair(sim, cfg)
    sim.reset(5)
    for k in range(1, round(cfg.duration_s / 0.05)):
        u = cfg.motor_at(k * 0.05)
        sim.step(u, u)
        net_a, net_b = np.zeros(6), np.zeros(6)
        wa = numpy_form._compute_into(sim.data, net_a).copy()
        wb = compiled._compute_into(sim.data, net_b)
        assert wa.tobytes() == wb.tobytes(), k
        assert net_a.tobytes() == net_b.tobytes(), k


@needs_numba
def test_compiled_and_numpy_trials_are_identical() -> None:
    """A whole trial with the numpy hydrodynamics equals one with the compiled kernels."""
    cfg = TrialConfig(height_m=0.05, duration_s=8.0)
    traces = []
    for compiled in (False, True):
        sim = Simulator(cfg.scene_params(), imu=cfg.imu, randomization=cfg.randomization)
        sim.hydro = _pair(sim, cfg)[int(compiled)]
        sim.reset(11)
        for k in range(1, round(cfg.duration_s / 0.05)):
            u = cfg.motor_at(k * 0.05)
            sim.step(u, u)
        traces.append((sim.imu_trace(), sim.ground_truth()))
    (ia, ga), (ib, gb) = traces
    for name in ("accel", "gyro", "angles"):
        assert getattr(ia, name).tobytes() == getattr(ib, name).tobytes()
    for name in ("pos", "quat", "ridge_force", "buoyancy", "drag"):
        assert getattr(ga, name).tobytes() == getattr(gb, name).tobytes()


def test_compiled_request_without_numba_is_refused(monkeypatch) -> None:
    cfg = TrialConfig(height_m=0.0)
    sim = Simulator(cfg.scene_params(), imu=cfg.imu, randomization=cfg.randomization)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    with pytest.raises(ValueError, match="numba"):
        _pair(sim, cfg)
    sc = sim.scene
    h = Hydrodynamics(
        sim.model,
        sc.displacing_geoms,
        sc.displacing_half_size,
        cfg.scene_params().water,
        gravity=9.81,
    )
    assert not h.compiled


@needs_numba
@pytest.mark.parametrize("quantise", [True, False])
def test_compiled_imu_samples_equal_numpy_bit_for_bit(quantise: bool) -> None:
    """The compiled IMU sample (filter, bias walk, noise, angles, quantisation) equals the
    numpy form for the same generator seed, including angles that wrap and saturate."""
    from paddysim.physics.imu import ImuModel, ImuParams

    params = ImuParams(quantise=quantise)
    models = [ImuModel(params, np.random.default_rng(4), compiled=c) for c in (False, True)]
    rng = np.random.default_rng(9)
    for k in range(400):
        x = rng.normal(0.0, 5.0, (params.oversample, 6))
        if k % 50 == 7:
            x[:, :3] *= 1e3  # beyond the accelerometer's full scale
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        a, b = (m.push_inputs(x.copy(), q.copy()) for m in models)
        assert a.t_s == b.t_s
        for name in ("accel", "gyro", "angles"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), (k, name)


@needs_numba
def test_trial_without_any_kernel_equals_trial_with_all(monkeypatch) -> None:
    """``kernels.AVAILABLE = False`` (every numpy form: hydrodynamics, ridge hardening,
    IMU inputs and samples, divergence check) gives the same trial, byte for byte."""
    cfg = TrialConfig(height_m=0.06, duration_s=9.0)
    out = []
    for available in (True, False):
        monkeypatch.setattr(kernels, "AVAILABLE", available)
        r = run_trial(cfg, 21)
        out.append(r)
    a, b = out
    for name in ("accel", "gyro", "angles", "motor"):
        assert getattr(a.imu, name).tobytes() == getattr(b.imu, name).tobytes()
    for name in ("t", "pos", "quat", "linvel", "ridge_force", "ridge_normal", "buoyancy", "drag"):
        assert getattr(a.ground_truth, name).tobytes() == getattr(b.ground_truth, name).tobytes()
    assert a.summary.t_contact_s == b.summary.t_contact_s
