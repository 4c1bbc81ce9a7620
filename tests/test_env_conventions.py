"""Gymnasium conventions of paddysim/RidgeCrossing-v0: the time limit, the spec, the
observation structure, depth frames and cameras, the registered vector entry point."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import paddysim
from paddysim.envs import RidgeCrossingEnv
from paddysim.envs.observation import observation_slices, observation_structure
from paddysim.envs.task import MAX_EPISODE_STEPS
from paddysim.physics.render import CAMERAS, CameraParams, camera_params

FORWARD = np.ones(2)


def test_registered_cap_is_the_tasks_constant_and_beyond_every_default_mission() -> None:
    spec = gym.spec(paddysim.RIDGE_CROSSING_ID)
    assert spec.max_episode_steps == MAX_EPISODE_STEPS == paddysim._MAX_EPISODE_STEPS
    env = RidgeCrossingEnv()
    longest = env.task.episode_steps(env.params.run_up_range_m[1])
    assert longest < MAX_EPISODE_STEPS  # the task's own limit ends a default episode first
    assert spec.vector_entry_point == "paddysim.envs.vector:make_grouped_vector_env"


@pytest.mark.parametrize(("features", "wheels"), [(False, False), (True, False), (True, True)])
def test_observation_structure_sums_to_the_sample(features: bool, wheels: bool) -> None:
    env = RidgeCrossingEnv(detector_features=features, proprioception=wheels, history=3)
    structure = env.observation_structure
    assert structure == observation_structure(detector_features=features, proprioception=wheels)
    assert 3 * sum(structure.values()) == env.observation_space.shape[0]
    assert list(structure)[:5] == ["accel", "gyro", "roll", "pitch", "command"]
    assert ("p_stranded" in structure) is features and ("wheel_current" in structure) is wheels
    newest, oldest = env.observation_slices(-1), env.observation_slices(0)
    width = sum(structure.values())
    assert newest["accel"] == slice(2 * width, 2 * width + 3) and oldest["accel"] == slice(0, 3)
    with pytest.raises(IndexError, match="outside a history of 3"):
        observation_slices(structure, 3, 3)


@pytest.mark.sim
def test_observation_slices_pick_the_newest_sample() -> None:
    env = RidgeCrossingEnv(proprioception=True, history=4, settle_s=0.5)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(FORWARD)
    s = env.observation_slices(-1)
    np.testing.assert_array_equal(obs[s["command"]], FORWARD)
    assert obs[s["accel"]][2] > 5.0  # about +g on Z' in the water
    assert obs[s["wheel_speed"]].min() > 0.0  # the wheels turn forward


@pytest.mark.sim
def test_time_limit_wrapper_truncates_without_a_cost() -> None:
    """Truncation is TimeLimit's (here a cap of 30 steps, shorter than the mission): the
    episode is cut, neither terminated nor charged a cost."""
    env = gym.make(paddysim.RIDGE_CROSSING_ID, ridge_height_m=0.0, max_episode_steps=30)
    env.reset(seed=0)
    steps = 0
    for _ in range(30):
        _, _, terminated, truncated, info = env.step(FORWARD)
        steps += 1
        assert not terminated
        if truncated:
            break
    assert truncated and steps == 30
    assert info["end_reason"] == "" and info["reward_abort"] == 0.0
    assert info["reward_strand"] == 0.0


def test_cameras_and_bad_camera() -> None:
    assert camera_params("side") == CameraParams()
    assert set(CAMERAS) == {"side", "chase", "top"}
    custom = CameraParams(distance=2.0)
    assert camera_params(custom) is custom
    with pytest.raises(ValueError, match=r"camera must be one of \['chase', 'side', 'top'\]"):
        RidgeCrossingEnv(camera="under")
    with pytest.raises(ValueError, match="render_mode must be None, 'rgb_array', 'depth_array'"):
        RidgeCrossingEnv(render_mode="depth")


@pytest.mark.sim
def test_depth_array_and_camera_choice() -> None:
    env = RidgeCrossingEnv(render_mode="depth_array", width=64, height=48, ridge_height_m=0.05)
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (48, 64) and depth.dtype == np.float32
    assert np.all(depth > 0.0)
    # the side camera stands 1.2 m from the robot: the nearest surface is closer than that
    assert 0.3 < float(depth.min()) < 1.2
    top = RidgeCrossingEnv(render_mode="rgb_array", width=64, height=48, camera="top")
    top.reset(seed=0)
    side = RidgeCrossingEnv(render_mode="rgb_array", width=64, height=48)
    side.reset(seed=0)
    a, b = top.render(), side.render()
    assert a.shape == b.shape == (48, 64, 3) and not np.array_equal(a, b)


@pytest.mark.sim
def test_make_vec_vector_entry_point_is_the_grouped_env() -> None:
    from paddysim.envs.vector import GroupedVectorEnv

    envs = gym.make_vec(
        paddysim.RIDGE_CROSSING_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        num_workers=2,
        ridge_height_m=0.0,
        settle_s=0.5,
    )
    try:
        assert isinstance(envs, GroupedVectorEnv) and envs.num_envs == 3
        obs, _ = envs.reset(seed=[5, 6, 7])
        single = gym.make(paddysim.RIDGE_CROSSING_ID, ridge_height_m=0.0, settle_s=0.5)
        np.testing.assert_array_equal(obs[1], single.reset(seed=6)[0])
    finally:
        envs.close()
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec(
            paddysim.RIDGE_CROSSING_ID, num_envs=0, vectorization_mode="vector_entry_point"
        )
