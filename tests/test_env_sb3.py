"""``paddysim.envs.sb3.Sb3VecEnv``: SB3's VecEnv over a same-step Gymnasium vector env gives
the episodes of SB3's own DummyVecEnv."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

# checked without importing it: stable_baselines3 loads torch, 2 s of every run's collection
# (the fast tier's included, which deselects these tests); the tests import what they use
if importlib.util.find_spec("stable_baselines3") is None:
    pytest.skip("stable_baselines3 is not installed", allow_module_level=True)


def test_sb3_vec_env_over_grouped_equals_dummy_vec_env() -> None:
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.vec_env import DummyVecEnv

    from paddysim.envs.sb3 import Sb3VecEnv
    from paddysim.envs.vector import GroupedVectorEnv, make_env_fns

    kw = {"ridge_height_range_m": (0.0, 0.02), "run_up_m": 0.30, "time_limit_s": 1.0}
    fns = make_env_fns(3, info_keys=("end_reason",), settle_s=0.2, **kw)
    ours = Sb3VecEnv(GroupedVectorEnv(fns, num_workers=2, autoreset_mode=AutoresetMode.SAME_STEP))
    ref = DummyVecEnv(fns)
    try:
        ours.seed(11)
        ref.seed(11)
        np.testing.assert_array_equal(ours.reset(), ref.reset())
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(45):
            a = rng.uniform(-1.0, 1.0, (3, 2))
            o1, r1, d1, i1 = ours.step(a)
            o2, r2, d2, i2 = ref.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(d1, d2)
            for x, y in zip(i1, i2, strict=True):
                assert x["end_reason"] == y["end_reason"]
                if "terminal_observation" in y:
                    np.testing.assert_array_equal(
                        x["terminal_observation"], y["terminal_observation"]
                    )
                    assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                else:
                    assert "terminal_observation" not in x
            ends += int(d1.sum())
        assert ends >= 6
    finally:
        ours.close()
        ref.close()


def test_sb3_vec_env_needs_same_step() -> None:
    from paddysim.envs.sb3 import Sb3VecEnv

    envs = gym.vector.SyncVectorEnv([lambda: gym.make("paddysim/RidgeCrossing-v0")])
    with pytest.raises(ValueError, match="SAME_STEP"):
        Sb3VecEnv(envs)
    envs.close()
