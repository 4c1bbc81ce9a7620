"""Lean ``info`` (``info_keys``) and the grouped vector env: same episodes, less traffic."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from paddysim.envs import RIDGE_CROSSING_ID, RidgeCrossingEnv
from paddysim.envs.ridge_crossing import INFO_KEYS_FEATURES, INFO_KEYS_REWARD

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

FORWARD = np.ones(2)


def _episode(env: gym.Env, seed: int, policy, max_steps: int = 400):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for k in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(k))
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("detector_features", [False, True])
def test_check_env_with_lean_info(detector_features: bool) -> None:
    keys = ("ridge_height", "end_reason") + (("p_stranded",) if detector_features else ())
    env = gym.make(
        RIDGE_CROSSING_ID, detector_features=detector_features, settle_s=0.5, info_keys=keys
    )
    check_env(env.unwrapped)


@pytest.mark.parametrize("detector_features", [False, True])
def test_lean_info_episodes_equal_full_info_episodes(detector_features: bool) -> None:
    """Observations, rewards and episode ends are the same; the lean info is the full
    info restricted to the keys asked for, in their order."""
    keys = ("end_reason", "ridge_height", "reward_ctrl", "t_contact")
    if detector_features:
        keys += ("t_detection",)

    def policy(k: int) -> np.ndarray:
        return FORWARD if k < 120 else np.array([-0.5, -0.4])

    kw = {"detector_features": detector_features, "ridge_height_range_m": (0.03, 0.07)}
    for seed in (3, 8):
        full = _episode(RidgeCrossingEnv(**kw), seed, policy)
        lean = _episode(RidgeCrossingEnv(info_keys=keys, **kw), seed, policy)
        assert len(full) == len(lean)
        for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(full, lean, strict=True):
            assert o1.tobytes() == o2.tobytes()
            assert (r1, te1, tr1) == (r2, te2, tr2)
            assert list(i2) == [k for k in keys if k in i1]
            for k in i2:
                assert i2[k] == i1[k]


def test_default_info_is_unchanged_and_none_means_all() -> None:
    a, b = RidgeCrossingEnv(), RidgeCrossingEnv(info_keys=None)
    _, ia = a.reset(seed=1)
    _, ib = b.reset(seed=1)
    assert list(ia) == list(ib) and "x_position" in ia
    _, _, _, _, ia = a.step(FORWARD)
    assert set(INFO_KEYS_REWARD) <= set(ia)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        (("ridge_height", "nope"), r"unknown info key\(s\) \['nope'\]"),
        (("p_stranded",), "detector_features=True"),
        ("ridge_height", "sequence of key names"),
    ],
)
def test_unknown_info_keys_are_refused(keys, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RidgeCrossingEnv(info_keys=keys)


def test_available_info_keys() -> None:
    plain = RidgeCrossingEnv().available_info_keys()
    feats = RidgeCrossingEnv(detector_features=True).available_info_keys()
    assert not set(INFO_KEYS_FEATURES) & set(plain)
    assert set(INFO_KEYS_FEATURES) <= set(feats) and "error" in plain


def test_grouped_vector_env_equals_sync_vector_env() -> None:
    """Same seeds, same actions: GroupedVectorEnv (3 envs on 2 workers) gives
    SyncVectorEnv's observations, rewards, ends and infos, across autoresets."""
    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    kw = {
        "ridge_height_range_m": (0.0, 0.02),
        "run_up_m": 0.30,  # the paper's layout: 1 s limits, not stretched by the run-up
        "time_limit_s": 1.0,
        "settle_s": 0.2,
    }
    fns = make_env_fns(3, info_keys=("end_reason", "ridge_height"), **kw)
    grouped = GroupedVectorEnv(fns, num_workers=2)
    sync = gym.vector.SyncVectorEnv(fns)
    try:
        assert grouped.observation_space == sync.observation_space
        assert grouped.action_space == sync.action_space
        og, ig = grouped.reset(seed=5)
        os_, is_ = sync.reset(seed=5)
        np.testing.assert_array_equal(og, os_)
        assert ig.keys() == is_.keys()
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(50):  # 20 steps per episode: two autoresets per env
            a = rng.uniform(-1.0, 1.0, (3, 2))
            g, s = grouped.step(a), sync.step(a)
            for x, y in zip(g[:4], s[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            assert g[4].keys() == s[4].keys()
            for k in g[4]:
                np.testing.assert_array_equal(g[4][k], s[4][k])
            ends += int(np.sum(g[2] | g[3]))
        assert ends >= 6
    finally:
        grouped.close()
        sync.close()


def test_grouped_vector_env_arguments() -> None:
    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    with pytest.raises(ValueError, match="at least one"):
        GroupedVectorEnv([])
    envs = GroupedVectorEnv(make_env_fns(2, settle_s=0.1), num_workers=4)
    try:
        assert envs.num_workers == 2 and envs.num_envs == 2
        with pytest.raises(ValueError, match="need 2 seeds"):
            envs.reset(seed=[1])
        obs, _ = envs.reset(seed=0)
        assert envs.observation_space.contains(obs)
    finally:
        envs.close()


def test_grouped_vector_env_same_step_autoreset_equals_sync() -> None:
    """``autoreset_mode=SAME_STEP``: an ended env is reset in the same step, its final
    observation and info in ``final_obs`` / ``final_info``, as SyncVectorEnv does."""
    from gymnasium.vector import AutoresetMode

    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    kw = {"ridge_height_range_m": (0.0, 0.02), "run_up_m": 0.30, "time_limit_s": 1.0}
    fns = make_env_fns(3, info_keys=("end_reason", "ridge_height"), settle_s=0.2, **kw)
    same = AutoresetMode.SAME_STEP
    grouped = GroupedVectorEnv(fns, num_workers=2, autoreset_mode=same)
    sync = gym.vector.SyncVectorEnv(fns, autoreset_mode=same)
    try:
        assert grouped.metadata["autoreset_mode"] == same
        np.testing.assert_array_equal(grouped.reset(seed=5)[0], sync.reset(seed=5)[0])
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(45):
            a = rng.uniform(-1.0, 1.0, (3, 2))
            g, s = grouped.step(a), sync.step(a)
            for x, y in zip(g[:4], s[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            assert g[4].keys() == s[4].keys()
            for k in g[4]:
                if k == "final_info":
                    for kk in s[4][k]:
                        np.testing.assert_array_equal(g[4][k][kk], s[4][k][kk])
                elif k == "final_obs":
                    for x, y in zip(g[4][k], s[4][k], strict=True):
                        assert (x is None and y is None) or np.array_equal(x, y)
                else:
                    np.testing.assert_array_equal(g[4][k], s[4][k])
            ends += int(np.sum(g[2] | g[3]))
        assert ends >= 6
    finally:
        grouped.close()
        sync.close()
    with pytest.raises(ValueError, match="autoreset_mode"):
        GroupedVectorEnv(fns, autoreset_mode=AutoresetMode.DISABLED)
