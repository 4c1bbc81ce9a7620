"""The RidgeCrossing Gymnasium environment: API, determinism, rewards, episode ends, bounds."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from paddysim.envs import RIDGE_CROSSING_ID, RidgeCrossingEnv, RidgeCrossingParams
from paddysim.envs.ridge_crossing import (
    BAND_DB_RANGE,
    N_OBS_DETECTOR,
    N_OBS_IMU,
    OBS_ACCEL,
    OBS_COMMAND,
    OBS_DETECTOR,
)
from paddysim.errors import SimulationDiverged
from paddysim.physics.imu import ImuParams
from paddysim.physics.params import DRIVE_SPEED_MPS, PAPER_RUN_UP_M, SceneParams, TankParams
from paddysim.trial.outcome import OutcomeParams, StrandingWindow, is_stranded, window_progress

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FORWARD = np.ones(2)
STOP = np.zeros(2)
TERMS = ("reward_progress", "reward_goal", "reward_ctrl", "reward_strand", "reward_abort")


def _run(env: gym.Env, policy, seed: int, max_steps: int = 10_000, options=None):
    """Roll out ``policy(obs) -> action``; return observations, rewards, infos, last flags."""
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    for _ in range(max_steps):
        obs, r, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos, (terminated, truncated)


@pytest.mark.parametrize("detector_features", [False, True])
def test_check_env(detector_features: bool) -> None:
    env = gym.make(RIDGE_CROSSING_ID, detector_features=detector_features, settle_s=0.5)
    check_env(env.unwrapped)  # warnings are errors (pyproject), so check_env's warnings fail
    assert env.observation_space.shape == (N_OBS_IMU + N_OBS_DETECTOR * detector_features,)


def test_make_with_module_prefix() -> None:
    env = gym.make("paddysim.envs:paddysim/RidgeCrossing-v0", ridge_height_m=0.0)
    assert isinstance(env.unwrapped, RidgeCrossingEnv)
    assert env.unwrapped.params.ridge_height_m == 0.0
    # through make's wrappers (passive checker, order enforcing): warnings are errors
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert obs in env.observation_space and isinstance(reward, float)
    assert not (terminated or truncated)


def test_same_seed_same_episode_different_seed_differs() -> None:
    """Two envs, same seed and actions: identical observations, rewards and infos."""
    actions = np.random.default_rng(7).uniform(-0.2, 1.0, size=(30, 2))

    def rollout(seed: int):
        env = RidgeCrossingEnv(settle_s=0.5, detector_features=True)
        obs, info = env.reset(seed=seed)
        out = [obs]
        rewards = []
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            out.append(obs)
            rewards.append(r)
            assert not (term or trunc)
        return np.array(out), np.array(rewards), info

    o1, r1, i1 = rollout(11)
    o2, r2, i2 = rollout(11)
    o3, r3, i3 = rollout(12)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert i1["ridge_height"] == i2["ridge_height"] and i1["sim_seed"] == i2["sim_seed"]
    assert i1["ridge_height"] != i3["ridge_height"] and i1["sim_seed"] != i3["sim_seed"]
    assert not np.array_equal(o1, o3)
    assert not np.array_equal(r1, r3)


def test_ridge_height_drawn_in_range_and_options_override() -> None:
    env = RidgeCrossingEnv(ridge_height_range_m=(0.02, 0.03), settle_s=0.0)
    heights = [env.reset(seed=s)[1]["ridge_height"] for s in range(6)]
    assert all(0.02 <= h <= 0.03 for h in heights)
    assert len(set(heights)) == len(heights)
    _, info = env.reset(seed=0, options={"ridge_height_m": 0.045})
    assert info["ridge_height"] == 0.045
    fixed = RidgeCrossingEnv(ridge_height_m=0.01, settle_s=0.0)
    assert {fixed.reset(seed=s)[1]["ridge_height"] for s in range(3)} == {0.01}


def test_reward_terms_add_up_and_info_has_no_observation_of_ground_truth() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.0, settle_s=0.5, ctrl_cost_weight=0.3)
    rng = np.random.default_rng(3)
    _, rewards, infos, _ = _run(env, lambda obs: rng.uniform(-1.0, 1.0, 2), seed=5, max_steps=40)
    for r, info in zip(rewards, infos[1:], strict=True):
        assert r == pytest.approx(sum(info[k] for k in TERMS), abs=1e-12)
    # the progress term is the weight times the world-X travel of each step
    x = np.array([i["x_position"] for i in infos])
    progress = np.array([i["reward_progress"] for i in infos[1:]])
    np.testing.assert_allclose(progress, 100.0 * np.diff(x), atol=1e-12)
    ctrl = np.array([i["reward_ctrl"] for i in infos[1:]])
    assert np.all(ctrl < 0.0)


def test_full_forward_low_ridge_reaches_goal() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.03)
    obs, rewards, infos, (terminated, truncated) = _run(env, lambda o: FORWARD, seed=1)
    last = infos[-1]
    assert terminated and not truncated
    assert last["reached_goal"] and last["end_reason"] == "goal"
    assert not last["stranded"]
    assert last["t_contact"] is not None  # it did touch the ridge on the way
    assert last["x_position"] - 0.1825 > last["goal_x"]
    assert last["reward_goal"] == 50.0
    # it got there by pushing through: goal bonus plus about 0.8 m of progress
    assert rewards.sum() > 100.0
    np.testing.assert_array_equal(obs[1:, OBS_COMMAND], np.ones((len(obs) - 1, 2)))


def test_full_forward_70mm_ridge_strands() -> None:
    """The episode ends at the first step where the outcome's stranding rule holds."""
    env = RidgeCrossingEnv(ridge_height_m=0.070)
    _, rewards, infos, (terminated, truncated) = _run(env, lambda o: FORWARD, seed=1)
    last = infos[-1]
    assert terminated and not truncated
    assert last["stranded"] and last["end_reason"] == "stranded"
    assert not last["reached_goal"]
    assert last["reward_strand"] == -100.0
    assert last["t_contact"] is not None and last["t"] > last["t_contact"]
    # the rule of paddysim.trial.outcome on the episode's x(t): true now, false one step before
    t = np.array([i["t"] for i in infos])
    x = np.array([i["x_position"] for i in infos])
    window = OutcomeParams().strand_window

    def progress(k: int) -> float:
        return window_progress(t[: k + 1], x[: k + 1], t[k] - window - 1e-9, t[k] + 1e-9)

    assert progress(len(t) - 1) < 0.010
    assert progress(len(t) - 2) >= 0.010
    assert rewards.sum() < 0.0


def test_stop_is_a_safe_abort() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.07, settle_s=0.5, abort_window_s=0.5)
    _, rewards, infos, (terminated, truncated) = _run(env, lambda o: STOP, seed=2)
    last = infos[-1]
    assert terminated and not truncated
    assert last["aborted"] and last["end_reason"] == "aborted"
    assert len(rewards) == 10  # 0.5 s of stopping
    assert last["reward_abort"] == -20.0
    assert rewards.sum() == pytest.approx(-20.0, abs=1.0)  # no progress, no control cost


def test_time_limit_is_judged_and_terminal() -> None:
    """The mission's limit is part of the task: clear of the ridge, the robot timed out
    (the abort cost) and the episode terminates; it is not truncated."""
    env = RidgeCrossingEnv(
        ridge_height_m=0.05, run_up_m=PAPER_RUN_UP_M, settle_s=0.0, time_limit_s=1.0
    )
    _, rewards, infos, (terminated, truncated) = _run(env, lambda o: FORWARD, seed=3)
    assert terminated and not truncated
    assert len(rewards) == 20
    last = infos[-1]
    assert last["timed_out"] and last["end_reason"] == "time_limit"
    assert last["reward_abort"] == -20.0 and last["reward_strand"] == 0.0


def test_time_limit_moves_with_the_run_up() -> None:
    """A run-up 0.18 m past the paper's adds 0.18 / 0.09 = 2 s (40 steps) of control."""
    run_up = PAPER_RUN_UP_M + 2.0 * DRIVE_SPEED_MPS
    for stretch, steps in ((True, 60), (False, 20)):
        env = RidgeCrossingEnv(
            ridge_height_m=0.0,
            run_up_m=run_up,
            settle_s=0.0,
            time_limit_s=1.0,
            stretch_time_limit=stretch,
        )
        _, rewards, infos, (terminated, truncated) = _run(env, lambda o: FORWARD, seed=3)
        assert terminated and not truncated and len(rewards) == steps, stretch
        assert infos[-1]["run_up"] == run_up


def test_leaving_the_tank_side_ends_the_episode() -> None:
    """A robot steering into the tank's side wall ends the episode (left_tank)."""
    env = RidgeCrossingEnv(ridge_height_m=0.0, settle_s=0.0)
    _, _, infos, (terminated, truncated) = _run(env, lambda o: np.array([0.3, 1.0]), seed=0)
    last = infos[-1]
    assert terminated and not truncated
    assert last["left_tank"] and last["end_reason"] == "left_tank"
    assert abs(last["y_position"]) + 0.12 <= 0.30  # stopped by the wall, not through it
    assert len(infos) < 300  # well before the 20 s time limit
    assert last["reward_abort"] == -20.0


def _yaw(quat: np.ndarray) -> float:
    """Heading (rad) of a unit quaternion (w, x, y, z) of a nearly level body."""
    return float(2.0 * np.arctan2(quat[3], quat[0]))


def test_steering_around_an_along_ridge_in_a_wide_tank() -> None:
    """A (privileged, ground-truth) lateral controller passes a 70 mm "along" ridge."""
    scene = SceneParams(tank=TankParams(width=1.0))
    env = RidgeCrossingEnv(ridge_height_m=0.07, orientation="along", scene=scene)
    state = {"info": None}

    def policy(obs: np.ndarray) -> np.ndarray:
        info = state["info"]
        yaw_target = np.clip(3.0 * (0.25 - info["y_position"]), -0.6, 0.6)  # rad, to y = 0.25 m
        turn = np.clip(2.0 * (yaw_target - _yaw(info["quaternion"])), -0.8, 0.8)
        return np.clip(np.array([1.0 - turn, 1.0 + turn]), -1.0, 1.0)

    obs, state["info"] = env.reset(seed=0)
    total = 0.0
    while True:
        obs, r, terminated, truncated, state["info"] = env.step(policy(obs))
        total += r
        if terminated or truncated:
            break
    last = state["info"]
    assert last["end_reason"] == "goal"
    assert last["t_contact"] is None  # it went around, never touching the ridge
    assert total > 100.0


def test_time_limit_on_the_ridge_counts_as_stranded() -> None:
    """Stopping while touching the ridge is no safe abort: left there, the robot strands."""
    env = RidgeCrossingEnv(ridge_height_m=0.07, run_up_m=PAPER_RUN_UP_M, time_limit_s=8.0)
    _, info = env.reset(seed=1)
    # push 0.5 s into the ridge, then stop there (after a 1 s push into the 20 mm cells'
    # stiffer column the stranding rule already fires at 5.15 s, before the time limit:
    # terminated, which is another test's case)
    while True:
        pushed = info["t_contact"] is not None and info["t"] >= info["t_contact"] + 0.5
        _, _, terminated, truncated, info = env.step(STOP if pushed else FORWARD)
        if terminated or truncated:
            break
    assert terminated and not truncated  # judged stranded: terminal, not a truncation
    assert info["stranded"] and not info["timed_out"] and info["end_reason"] == "stranded"
    assert info["ridge_normal_force"] > 0.05
    assert info["reward_strand"] == -100.0 and info["reward_abort"] == 0.0


def test_divergence_terminates(monkeypatch: pytest.MonkeyPatch) -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.0, settle_s=0.0)
    env.reset(seed=0)
    obs1, *_ = env.step(FORWARD)

    def boom(u_left: float, u_right: float):
        raise SimulationDiverged("simulation diverged at t = 0.1 s: test")

    monkeypatch.setattr(env._sim, "step", boom)
    obs2, r, terminated, truncated, info = env.step(FORWARD)
    assert terminated and not truncated
    assert info["diverged"] and info["end_reason"] == "diverged"
    assert "diverged" in info["error"]
    np.testing.assert_array_equal(obs2, obs1)
    assert r == pytest.approx(-0.02)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(FORWARD)


def test_observations_inside_the_space() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.05, settle_s=0.0, detector_features=True)
    rng = np.random.default_rng(0)
    obs, *_ = _run(env, lambda o: rng.uniform(-1.0, 1.0, 2), seed=4, max_steps=120)
    assert all(o in env.observation_space for o in obs)
    # before the window covers the 2-8 s band, the band powers sit at the floor
    np.testing.assert_array_equal(obs[0, OBS_DETECTOR][2:4], [BAND_DB_RANGE[0]] * 2)
    assert np.all(obs[-1, OBS_DETECTOR][2:4] > BAND_DB_RANGE[0])
    assert set(np.unique(obs[:, OBS_DETECTOR][:, 4])) <= {0.0, 1.0}


def test_saturated_imu_stays_inside_the_bounds() -> None:
    """Bounds follow the IMU's full scale; at rest Z' reads +g, beyond a 5 m/s^2 range."""
    imu = ImuParams(accel_full_scale=5.0)
    env = RidgeCrossingEnv(ridge_height_m=0.0, settle_s=0.0, imu=imu)
    assert env.observation_space.high[OBS_ACCEL].tolist() == [5.0] * 3
    obs, *_ = _run(env, lambda o: FORWARD, seed=0, max_steps=10)
    # the top 16-bit register value is one LSB below full scale
    np.testing.assert_array_equal(obs[:, 2], 5.0 - imu.accel_lsb)
    assert all(o in env.observation_space for o in obs)


def test_detector_flag_latches() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.05, detector_features=True)
    obs, _, infos, _ = _run(env, lambda o: FORWARD, seed=1)
    flag = obs[:, OBS_DETECTOR][:, 4]
    assert np.all(np.diff(flag) >= 0.0)  # once 1, stays 1
    for o, info in zip(obs, infos, strict=True):
        assert (o[OBS_DETECTOR][4] == 1.0) == info["collision_detected"]
    last = infos[-1]
    if last["collision_detected"]:
        assert last["t_detection"] > last["t_collision_estimate"]
    # the risk row mirrors info["p_stranded"] (-1 / None before the first estimate)
    for o, info in zip(obs, infos, strict=True):
        p = info["p_stranded"]
        assert o[OBS_DETECTOR][5] == (-1.0 if p is None else p)
        assert (p is None) == (info["t_risk"] is None)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ridge_height_m": 0.2}, "ridge_height_m"),
        ({"ridge_height_m": -0.01}, "ridge_height_m"),
        ({"ridge_height_range_m": (0.05, 0.01)}, "ridge_height_range_m"),
        ({"ridge_height_range_m": (0.0, 0.5)}, "ridge_height_range_m"),
        ({"orientation": "diagonal"}, "orientation"),
        ({"time_limit_s": 0.0}, "time_limit_s"),
        ({"time_limit_s": 0.01}, "time_limit_s"),
        ({"settle_s": -1.0}, "settle_s"),
        ({"strand_penalty": -5.0}, "strand_penalty"),
        ({"ctrl_cost_weight": float("nan")}, "ctrl_cost_weight"),
        ({"strand_min_command": 0.0}, "strand_min_command"),
        ({"stop_command": 0.9}, "stop_command"),
        ({"abort_window_s": 0.0}, "abort_window_s"),
        ({"detector_wavelet": "haar"}, "unknown wavelet"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"width": 0}, "width and height"),
        ({"history": 0}, "history"),
        ({"history": 2.0}, "history"),
    ],
)
def test_bad_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RidgeCrossingEnv(**kwargs)


def test_unknown_keyword_is_named() -> None:
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['ridge_hieght_m'\]"):
        RidgeCrossingEnv(ridge_hieght_m=0.03)
    with pytest.raises(TypeError, match="ridge_hieght_m"):
        gym.make(RIDGE_CROSSING_ID, ridge_hieght_m=0.03)


def test_every_task_parameter_is_a_keyword_and_in_the_docs() -> None:
    """The keywords come from RidgeCrossingParams; each is in the docstring and docs/env.md."""
    docs = (Path(__file__).resolve().parents[1] / "docs" / "env.md").read_text()
    for f in fields(RidgeCrossingParams):
        assert f"`{f.name}`" in (RidgeCrossingEnv.__doc__ or ""), f.name
        assert f"`{f.name}`" in docs, f.name
    env = RidgeCrossingEnv(goal_reward=7.0, history=3, settle_s=0.0)
    assert env.params == RidgeCrossingParams(goal_reward=7.0, history=3, settle_s=0.0)


def test_bad_action_and_option() -> None:
    env = RidgeCrossingEnv(ridge_height_m=0.0, settle_s=0.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(FORWARD)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="action"):
        env.step(np.ones(3))
    with pytest.raises(ValueError, match="ridge_height_m"):
        env.reset(seed=0, options={"ridge_height_m": 0.5})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"height": 0.02})


def test_risk_estimate_after_a_detection() -> None:
    """With a risk model, info["p_stranded"] appears at or after the first contact and is a
    probability; before it, None."""
    from detector.profiles import load_profile

    if load_profile("paddysim").risk is None:
        pytest.skip("the paddysim detector profile has no risk model")
    env = RidgeCrossingEnv(ridge_height_m=0.06, detector_features=True)
    _, _, infos, _ = _run(env, lambda o: FORWARD, seed=2)
    made = [i for i in infos if i["p_stranded"] is not None]
    assert made, "no risk estimate in a 60 mm full-forward episode"
    first = made[0]
    assert 0.0 <= first["p_stranded"] <= 1.0
    assert first["t_risk"] <= first["t"] + 1e-9
    assert infos[0]["p_stranded"] is None


def test_streamed_stranding_rule_is_the_trial_outcome_rule() -> None:
    """StrandingWindow (env) gives what window_progress + is_stranded (trial outcome) give
    on the same samples: a robot rocking on its lobes is stuck, a driving one is not."""
    dt = 0.05
    t = np.round(np.arange(0, 121) * dt, 9)
    rocking = 0.5 + 0.008 * np.sin(2 * np.pi * 1.33 * t)  # +-8 mm, no net progress
    driving = 0.5 + 0.08 * t  # 80 mm/s
    p = OutcomeParams()
    for x, stuck in ((rocking, True), (driving, False)):
        w = StrandingWindow(dt, p)
        w.clear(float(t[0]), float(x[0]))
        streamed = [
            w.push(float(tk), float(xk), touching=k > 10)
            for k, (tk, xk) in enumerate(zip(t[1:], x[1:], strict=True), start=1)
        ]
        for k in range(w.steps, len(t)):
            prog = window_progress(t[: k + 1], x[: k + 1], t[k - w.steps], t[k], p)
            assert streamed[k - 1] == is_stranded(k > 10, prog, p)
        assert streamed[-1] == stuck
        assert not any(streamed[: w.steps - 1])  # nothing before the window is full
    # no contact, no stranding, however stuck
    w = StrandingWindow(dt, p)
    w.clear(0.0, 0.5)
    assert not any(
        w.push(float(tk), float(xk), False) for tk, xk in zip(t[1:], rocking[1:], strict=True)
    )
