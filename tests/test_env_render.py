"""RidgeCrossing for RL users: registration on import, rendering, video, history, vector envs."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import paddysim
from paddysim.envs import RidgeCrossingEnv
from paddysim.envs.ridge_crossing import N_OBS_DETECTOR, N_OBS_IMU
from paddysim.physics.render import RenderUnavailable, TrialRenderer
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FORWARD = np.ones(2)
W, H = 160, 120  # small frames: rendering runs on the CPU (llvmpipe) here


def _python(code: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


def test_import_paddysim_registers_the_env_without_loading_mujoco() -> None:
    code = (
        "import sys, gymnasium as gym, paddysim\n"
        "assert 'mujoco' not in sys.modules, 'import paddysim loaded mujoco'\n"
        "env = gym.make('paddysim/RidgeCrossing-v0', ridge_height_m=0.0)\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "RidgeCrossingEnv"


def test_headless_default_is_egl_and_a_preset_backend_is_kept() -> None:
    base = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    base.pop("MUJOCO_GL", None)
    code = "import os, paddysim; print(os.environ.get('MUJOCO_GL'))"
    assert _python(code, base).stdout.strip() == "egl"
    assert _python(code, {**base, "MUJOCO_GL": "osmesa"}).stdout.strip() == "osmesa"
    assert _python(code, {**base, "DISPLAY": ":0"}).stdout.strip() == "None"


def test_no_gl_backend_is_one_line_naming_mujoco_gl(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_backend(*args, **kwargs):
        raise ImportError("Failed to import OpenGL backend (MUJOCO_GL='egl'): libEGL.so\nmore")

    monkeypatch.setattr(mujoco, "Renderer", no_backend)
    sim = Simulator(TrialConfig(height_m=0.0).scene_params())
    with pytest.raises(RenderUnavailable, match="MUJOCO_GL") as err:
        TrialRenderer(sim.model, width=W, height=H)
    assert "\n" not in str(err.value)


def test_check_env_with_rendering() -> None:
    env = gym.make(
        paddysim.RIDGE_CROSSING_ID, render_mode="rgb_array", width=W, height=H, settle_s=0.5
    )
    check_env(env.unwrapped)  # renders too (warnings are errors)
    assert env.metadata["render_fps"] == 20
    assert "rgb_array" in env.metadata["render_modes"]


def test_frame_has_the_size_and_is_not_blank() -> None:
    env = RidgeCrossingEnv(render_mode="rgb_array", width=W, height=H, ridge_height_m=0.05)
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.shape == (H, W, 3) and frame.dtype == np.uint8
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 50  # a picture, not a flat fill
    assert frame.std() > 10.0
    env.close()


def test_human_mode_without_display_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    if "human" in RidgeCrossingEnv.metadata["render_modes"]:
        pytest.skip("a display exists here")
    with pytest.raises(ValueError, match="display"):
        RidgeCrossingEnv(render_mode="human")


def test_robot_moves_against_the_ridge_in_the_picture() -> None:
    """Driving forward, the robot's pixels approach the ridge's (the camera tracks the robot,
    so the world-fixed ridge moves left towards it) and the wheels turn."""
    config = TrialConfig(height_m=0.05)
    sim = Simulator(config.scene_params(), imu=config.imu, randomization=config.randomization)
    sim.reset(0)
    model = sim.model
    robot = {g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name != "world"}
    ridge_root = model.body("ridge_link").id
    ridge = {g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == ridge_root}
    robot -= ridge
    r = TrialRenderer(model, width=W, height=H)

    def columns() -> tuple[float, float, np.ndarray]:
        seg = r.segment(sim.data)
        cols = np.arange(W)[None, :].repeat(H, axis=0)
        is_robot = np.isin(seg, list(robot))
        is_ridge = np.isin(seg, list(ridge))
        assert is_robot.sum() > 100 and is_ridge.sum() > 20
        return float(cols[is_robot].mean()), float(cols[is_ridge].mean()), r.frame(sim.data)

    robot0, ridge0, f0 = columns()
    for _ in range(30):  # 1.5 s at full forward: about 0.1 m
        sim.step(1.0, 1.0)
    robot1, ridge1, f1 = columns()
    r.close()
    assert (ridge1 - robot1) < (ridge0 - robot0) - 5.0  # pixels
    assert np.abs(f1.astype(int) - f0.astype(int)).sum() > 0


def test_video_of_a_short_trial(tmp_path) -> None:
    pytest.importorskip("imageio")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    from paddysim.physics.render import render_trial_video

    config = TrialConfig(height_m=0.03, duration_s=1.0, motor_on_s=0.2, motor_off_s=1.0)
    out = tmp_path / "trial.mp4"
    n = render_trial_video(config, 0, out, width=W, height=H)
    assert n == 20  # one frame per IMU sample, 1 s at 20 Hz
    n_read, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))  # (imageio's reader
    assert (n_read, seconds) == (20, pytest.approx(1.0))  # leaks a pipe: ResourceWarning)
    assert not list(tmp_path.glob(".*tmp*"))  # the temporary file was renamed


def test_history_stacks_the_last_k_samples() -> None:
    k = 4
    one = RidgeCrossingEnv(ridge_height_m=0.02, settle_s=0.5, detector_features=True)
    stacked = RidgeCrossingEnv(ridge_height_m=0.02, settle_s=0.5, detector_features=True, history=k)
    n = N_OBS_IMU + N_OBS_DETECTOR
    assert stacked.observation_space.shape == (k * n,)
    o1, _ = one.reset(seed=5)
    ok, _ = stacked.reset(seed=5)
    assert ok in stacked.observation_space
    np.testing.assert_array_equal(ok.reshape(k, n)[-1], o1)
    prev = ok
    for _ in range(6):
        o1, *_ = one.step(FORWARD)
        ok, *_ = stacked.step(FORWARD)
        frames = ok.reshape(k, n)
        np.testing.assert_array_equal(frames[-1], o1)  # newest last
        np.testing.assert_array_equal(frames[:-1], prev.reshape(k, n)[1:])  # shifted by one
        prev = ok
    # the history at reset holds real settle samples, not copies of the newest one
    assert not np.array_equal(stacked.reset(seed=5)[0].reshape(k, n)[0], o1)


def test_reused_simulator_gives_the_same_episode_as_a_fresh_one() -> None:
    """With a fixed height and run-up the env keeps its compiled model across resets; same
    seed, same episode as a fresh env."""
    actions = np.random.default_rng(1).uniform(0.0, 1.0, size=(40, 2))

    def rollout(env: RidgeCrossingEnv, seed: int) -> np.ndarray:
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(a)[0] for a in actions]
        return np.array(obs)

    env = RidgeCrossingEnv(ridge_height_m=0.06, run_up_m=0.30, settle_s=0.5)
    first = rollout(env, 3)
    sim = env._sim
    rollout(env, 4)
    again = rollout(env, 3)
    assert env._sim is sim  # not rebuilt
    fresh = rollout(RidgeCrossingEnv(ridge_height_m=0.06, run_up_m=0.30, settle_s=0.5), 3)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, fresh)


def test_two_async_envs_step_and_reset() -> None:
    envs = gym.make_vec(
        paddysim.RIDGE_CROSSING_ID,
        num_envs=2,
        vectorization_mode="async",
        ridge_height_m=0.0,
        run_up_m=0.30,  # the paper's layout: the time limit is not stretched
        settle_s=0.5,
        time_limit_s=0.5,
    )
    try:
        obs, _ = envs.reset(seed=[7, 8])
        assert obs.shape == (2, N_OBS_IMU)
        single = RidgeCrossingEnv(ridge_height_m=0.0, run_up_m=0.30, settle_s=0.5, time_limit_s=0.5)
        np.testing.assert_array_equal(obs[0], single.reset(seed=7)[0])
        terminated = np.zeros(2, dtype=bool)
        for _ in range(10):  # the 0.5 s time limit: judged (timed out), terminal
            obs, rewards, terminated, truncated, _ = envs.step(np.ones((2, 2)))
        assert terminated.all() and not truncated.any()
        assert rewards.shape == (2,) and np.all(rewards < 0.0)  # forward then timed out
        obs, *_ = envs.step(np.ones((2, 2)))  # next-step autoreset: fresh episodes
        assert obs.shape == (2, N_OBS_IMU) and np.all(np.isfinite(obs))
    finally:
        envs.close()


def test_simulate_video_flag(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from paddysim.cli import main

    pytest.importorskip("imageio")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out, video = tmp_path / "t.mcap", tmp_path / "t.mp4"
    argv = ["simulate", "--height", "0", "--duration", "0.5", "--out", str(out)]
    assert main([*argv, "--video", str(tmp_path / "t.avi")]) == 2
    assert "--video" in capsys.readouterr().err and not out.exists()  # checked before running
    assert main([*argv, "--video", str(video)]) == 0
    assert out.exists() and imageio_ffmpeg.count_frames_and_secs(str(video))[0] == 10
