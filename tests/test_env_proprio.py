"""The env's proprioception (issue 18 item 4): wheel encoder speed and motor current in the
observation, the risk row fed the wheel channels, everything else unchanged."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from paddysim.envs import RIDGE_CROSSING_ID, RidgeCrossingEnv
from paddysim.envs.ridge_crossing import (
    N_OBS_DETECTOR,
    N_OBS_IMU,
    N_OBS_WHEELS,
    OBS_DETECTOR,
    WHEEL_CURRENT_BOUND,
    WHEEL_SPEED_BOUND,
    sample_layout,
)
from paddysim.physics.params import MotorParams
from paddysim.physics.simulator import Simulator
from paddysim.physics.wheel_sensors import (
    WheelSensorParams,
    WheelSensorStream,
    measure_wheels,
    noise_rng,
)

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FORWARD = np.ones(2)


def _episode(env: RidgeCrossingEnv, seed: int, steps: int) -> list[tuple[Any, ...]]:
    obs, info = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(obs, 0.0, False, False, info)]
    for k in range(steps):
        u = FORWARD if k < 60 else np.array([-0.7, -0.5])
        obs, r, term, trunc, info = env.step(u)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("detector_features", [False, True])
def test_check_env_with_proprioception(detector_features: bool) -> None:
    env = gym.make(
        RIDGE_CROSSING_ID,
        detector_features=detector_features,
        proprioception=True,
        settle_s=0.5,
    )
    check_env(env.unwrapped)  # warnings are errors (pyproject)
    n = N_OBS_IMU + N_OBS_DETECTOR * detector_features + N_OBS_WHEELS
    assert env.observation_space.shape == (n,)


def test_bounds_and_layout() -> None:
    env = RidgeCrossingEnv(proprioception=True, detector_features=True, history=3)
    lay = sample_layout(detector_features=True, proprioception=True)
    assert lay["detector"] == OBS_DETECTOR  # the detector rows do not move
    assert lay["wheel_speed"] == slice(16, 18) and lay["wheel_current"] == slice(18, 20)
    per = env.observation_space.high.reshape(3, -1)[0]
    v = WHEEL_SPEED_BOUND * MotorParams().no_load_speed
    i = WHEEL_CURRENT_BOUND * WheelSensorParams().stall_current
    assert per[lay["wheel_speed"]].tolist() == [v, v]
    assert per[lay["wheel_current"]].tolist() == [i, i]
    low = env.observation_space.low.reshape(3, -1)[0]
    assert low[16:].tolist() == [-v, -v, -i, -i]
    lay_off = sample_layout(detector_features=False, proprioception=True)
    assert lay_off["wheel_speed"] == slice(10, 12)


@pytest.mark.parametrize("detector_features", [False, True])
def test_off_is_the_old_env_and_on_only_adds_the_wheel_rows(detector_features: bool) -> None:
    """Default (no keyword) and ``proprioception=False`` give the same episode bit for bit;
    with it on, every other row, reward, end and info is unchanged (the risk row too while
    the profile's risk model takes no wheel channels)."""
    kw = {"detector_features": detector_features, "ridge_height_range_m": (0.04, 0.07)}
    default = _episode(RidgeCrossingEnv(**kw), 5, 90)
    off = _episode(RidgeCrossingEnv(proprioception=False, **kw), 5, 90)
    on_env = RidgeCrossingEnv(proprioception=True, **kw)
    on = _episode(on_env, 5, 90)
    assert len(default) == len(off) == len(on) > 60
    n_old = N_OBS_IMU + N_OBS_DETECTOR * detector_features
    feats = on_env.observer.features
    wheel_risk = feats is not None and feats.risk is not None and feats.risk.uses_wheels
    for a, b, c in zip(default, off, on, strict=True):
        assert a[0].tobytes() == b[0].tobytes()
        assert c[0].shape == (n_old + N_OBS_WHEELS,)
        keep = np.arange(n_old)
        if wheel_risk:  # the risk row (15) legitimately differs
            keep = keep[keep != OBS_DETECTOR.stop - 1]
        assert c[0][keep].tobytes() == a[0][keep].tobytes()
        assert a[1:4] == b[1:4] == c[1:4]
        assert list(a[4]) == list(b[4]) == list(c[4])
        for k in a[4]:
            if wheel_risk and k in ("p_stranded", "t_risk"):
                continue
            assert np.array_equal(a[4][k], c[4][k]) or a[4][k] == c[4][k], k


def test_wheel_rows_are_the_simulated_sensors() -> None:
    """The rows equal the simulator's own encoder and current channels of the episode
    (``measure_wheels`` over the whole trace), from the reset sample on; within a step of
    the true speed."""
    env = RidgeCrossingEnv(proprioception=True, ridge_height_m=0.055, settle_s=1.0)
    eps = _episode(env, 3, 80)
    lay = sample_layout(detector_features=False, proprioception=True)
    obs = np.array([e[0] for e in eps])
    sim = env._sim
    assert sim is not None
    channels = sim.wheel_channels()
    settle = env.task.settle_steps
    k_t = MotorParams().stall_torque / WheelSensorParams().stall_current
    ref_speed = channels.velocity[settle : settle + len(eps)]
    ref_effort = channels.effort[settle : settle + len(eps)]
    assert obs[:, lay["wheel_speed"]].tobytes() == ref_speed.tobytes()
    np.testing.assert_allclose(obs[:, lay["wheel_current"]] * k_t, ref_effort, rtol=1e-12)
    angle = sim.wheel_truth()[settle : settle + len(eps), 0:2]
    res = WheelSensorParams().resolution
    # the encoder speed is a count difference: summed, it is the wheel's turn within a count
    turned = np.cumsum(obs[1:, lay["wheel_speed"]], axis=0) * env.dt
    np.testing.assert_allclose(turned, angle[1:] - angle[0], rtol=0, atol=1.01 * res)
    assert np.max(np.abs(turned - (angle[1:] - angle[0]))) > 0.0  # quantised, not the truth
    assert all(o in env.observation_space for o in obs)
    moving = obs[10:60, lay["wheel_speed"]]
    assert np.all(moving > 0.5)  # driving forward at about the no-load speed


def test_stream_equals_measure_wheels_bitwise() -> None:
    params = WheelSensorParams(current_offset=(0.01, -0.02), current_gain=(1.03, 0.98))
    motor = MotorParams()
    rng = np.random.default_rng(7)
    angle = np.cumsum(rng.uniform(0.0, 0.08, size=(50, 2)), axis=0)
    torque = rng.uniform(-1.0, 1.0, size=(50, 2))
    ref = measure_wheels(params, motor, 0.05, angle, torque, noise_rng(11))
    stream = WheelSensorStream(params, motor, 0.05, 11)
    out = [stream.push(a, t) for a, t in zip(angle, torque, strict=True)]
    speed = np.array([s for s, _ in out])
    effort = np.array([c for _, c in out]) * stream.torque_constant
    assert speed.tobytes() == ref.velocity.tobytes()
    assert effort.tobytes() == ref.effort.tobytes()


def test_history_stacks_the_wheel_rows() -> None:
    one = RidgeCrossingEnv(proprioception=True, ridge_height_m=0.03, settle_s=0.5)
    four = RidgeCrossingEnv(proprioception=True, ridge_height_m=0.03, settle_s=0.5, history=4)
    a, b = _episode(one, 2, 30), _episode(four, 2, 30)
    for k, ((o1, *_), (o4, *_)) in enumerate(zip(a, b, strict=True)):
        frames = o4.reshape(4, -1)
        assert frames[-1].tobytes() == o1.tobytes()
        if k >= 3:
            assert frames[0].tobytes() == a[k - 3][0].tobytes()


def test_risk_row_gets_the_wheel_channels(monkeypatch: pytest.MonkeyPatch) -> None:
    """An estimator whose ``push`` declares ``wheels`` receives ``(speed_l, speed_r,
    effort_l, effort_r)`` (rad/s, N m) of every sample with proprioception on, and None
    without it (the plug-in convention)."""
    import detector.assessment.risk as risk_mod

    seen: list[Any] = []
    base = risk_mod.OnlineRisk

    class WheelRisk(base):  # type: ignore[misc, valid-type]
        def push(self, t, accel, gyro, u_m, detections=(), wheels=None):  # type: ignore[no-untyped-def]
            seen.append(wheels)
            return super().push(t, accel, gyro, u_m, detections)

    monkeypatch.setattr(risk_mod, "OnlineRisk", WheelRisk)
    env = RidgeCrossingEnv(proprioception=True, detector_features=True, settle_s=0.5)
    if env.observer.risk_profile() is None:
        pytest.skip("the paddysim profile has no risk model")
    eps = _episode(env, 1, 20)
    assert len(seen) == env.task.settle_steps + len(eps)  # every sample from the reset on
    lay = sample_layout(detector_features=True, proprioception=True)
    last = eps[-1][0]
    k_t = MotorParams().stall_torque / WheelSensorParams().stall_current
    speed_l, speed_r, eff_l, eff_r = seen[-1]
    assert (speed_l, speed_r) == tuple(last[lay["wheel_speed"]])
    np.testing.assert_allclose([eff_l, eff_r], last[lay["wheel_current"]] * k_t, rtol=1e-12)
    seen.clear()
    _episode(RidgeCrossingEnv(detector_features=True, settle_s=0.5), 1, 5)
    assert seen and all(w is None for w in seen)


def test_simulator_latest_wheel_truth() -> None:
    from paddysim.physics.params import SceneParams

    sim = Simulator(SceneParams())
    with pytest.raises(RuntimeError, match="reset"):
        sim.latest_wheel_truth()
    sim.reset(0)
    for _ in range(3):
        sim.step(1.0, 1.0)
    assert sim.latest_wheel_truth().tobytes() == sim.wheel_truth()[-1].tobytes()
