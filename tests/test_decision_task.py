"""paddysim/RidgeDecision-v0, the cost-derived back-off rule and the numpy policy."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import paddysim
from paddysim.envs.backoff_rule import BACK_OFF, KEEP, RiskThresholdRule, back_off_values
from paddysim.envs.decision_task import FEATURES, N_FEATURES, decision_slices
from paddysim.envs.mlp_policy import MlpPolicy
from paddysim.envs.params import RidgeCrossingParams
from paddysim.envs.policies import FORWARD
from paddysim.physics.params import RidgeParams


def test_threshold_from_the_rewards_costs() -> None:
    v = back_off_values(RidgeCrossingParams(), RidgeParams(), back_off_s=2.0)
    assert v.cross == pytest.approx(100.0 * (0.1825 + 0.1825 + 0.10 + 0.05) + 50.0)
    assert v.strand == -100.0
    assert v.back_off == pytest.approx(-100.0 * 0.09 * 2.0 - 20.0)
    assert v.threshold == pytest.approx((101.5 + 38.0) / (101.5 + 100.0))
    # a dearer stranding makes backing off pay earlier; a dearer abort later
    dear = back_off_values(RidgeCrossingParams(strand_penalty=300.0), RidgeParams(), 2.0)
    cheap = back_off_values(RidgeCrossingParams(abort_penalty=60.0), RidgeParams(), 2.0)
    assert dear.threshold < v.threshold < cheap.threshold


def test_risk_rule_acts_on_the_first_row() -> None:
    rule = RiskThresholdRule(0.6)
    obs = np.zeros(N_FEATURES)
    obs[0] = -1.0  # no estimate yet
    assert rule.act(obs) == KEEP
    obs[0] = 0.61
    assert rule.act(obs) == BACK_OFF
    with pytest.raises(ValueError, match="threshold must be a probability"):
        RiskThresholdRule(1.5)


def _tiny_policy(rng: np.random.Generator, n_in: int = N_FEATURES) -> MlpPolicy:
    return MlpPolicy(
        obs_mean=rng.normal(size=n_in),
        obs_var=rng.uniform(0.5, 2.0, size=n_in),
        clip_obs=10.0,
        epsilon=1e-8,
        layers=((rng.normal(size=(8, n_in)), rng.normal(size=8)),),
        head=(rng.normal(size=(2, 8)), rng.normal(size=2)),
        meta={"note": "test"},
    )


def test_mlp_policy_round_trip_and_forward_pass(tmp_path) -> None:
    policy = _tiny_policy(np.random.default_rng(1))
    path = tmp_path / "p.npz"
    policy.save(path)
    back = MlpPolicy.load(path)
    assert back.meta == {"note": "test"} and back.n_actions == 2
    obs = np.linspace(-1.0, 1.0, N_FEATURES)
    z = np.clip((obs - policy.obs_mean) / np.sqrt(policy.obs_var + 1e-8), -10.0, 10.0)
    (w0, b0), (wh, bh) = policy.layers[0], policy.head
    expected = wh @ np.tanh(w0 @ z + b0) + bh  # the network written out
    np.testing.assert_allclose(back.logits(obs), expected, rtol=1e-12)
    assert back.act(obs) == int(np.argmax(expected))
    assert [back.act(obs) for _ in range(5)] == [back.act(obs)] * 5  # deterministic
    assert not list(tmp_path.glob(".p.npz.*"))  # no temporary file left behind


def test_mlp_policy_rejects_bad_files(tmp_path) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, obs_mean=np.zeros(3))
    with pytest.raises(ValueError, match="not a policy file"):
        MlpPolicy.load(bad)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="layer 0 has weight"):
        MlpPolicy(
            obs_mean=np.zeros(3),
            obs_var=np.ones(3),
            clip_obs=10.0,
            epsilon=1e-8,
            layers=((rng.normal(size=(4, 5)), np.zeros(4)),),
            head=(np.zeros((2, 4)), np.zeros(2)),
        )


def test_shipped_policy_loads_and_acts_without_torch() -> None:
    """The shipped weights load and act in a process where torch cannot be imported."""
    code = (
        "import sys\n"
        "class NoTorch:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('torch', 'stable_baselines3'):\n"
        "            raise ImportError(f'{name} is blocked in this test')\n"
        "sys.meta_path.insert(0, NoTorch())\n"
        "import numpy as np\n"
        "from paddysim.envs.mlp_policy import shipped_policy\n"
        "from paddysim.envs.decision_task import N_FEATURES\n"
        "p = shipped_policy()\n"
        "obs = np.zeros(N_FEATURES); obs[0] = -1.0\n"
        "print(p.n_actions, p.obs_mean.shape[0] == N_FEATURES, p.act(obs), p.act(obs))\n"
        "assert 'torch' not in sys.modules\n"
    )
    src = str(Path(paddysim.__file__).resolve().parents[1])  # this checkout's sources
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env
    )
    assert out.returncode == 0, out.stderr
    n, width_ok, a1, a2 = out.stdout.split()
    assert n == "2" and width_ok == "True" and a1 == a2 == "0"  # no risk yet: keep going


def test_feature_table_names_are_unique() -> None:
    names = [f.name for f in FEATURES]
    assert len(set(names)) == len(names) == N_FEATURES
    assert decision_slices()["p_stranded"] == 0  # the rule reads row 0


@pytest.mark.sim
def test_decision_env_keeping_on_is_the_low_level_forward_episode() -> None:
    """Always *keep going* on the decision env gives the low-level full-forward return,
    step for step summed, on the same reset seed."""
    seed = 3
    low = gym.make(paddysim.RIDGE_CROSSING_ID, ridge_height_m=0.06)
    low.reset(seed=seed)
    total_low, n_low = 0.0, 0
    while True:
        _, r, te, tr, info_low = low.step(FORWARD)
        total_low += r
        n_low += 1
        if te or tr:
            break
    env = gym.make(paddysim.RIDGE_DECISION_ID, ridge_height_m=0.06)
    obs, _ = env.reset(seed=seed)
    assert obs.shape == (N_FEATURES,) and env.observation_space.contains(obs)
    total, n = 0.0, 0
    while True:
        obs, r, te, tr, info = env.step(KEEP)
        total += r
        n += info["env_steps"]
        assert env.observation_space.contains(obs)
        if te or tr:
            break
    assert n == n_low and info["end_reason"] == info_low["end_reason"] == "stranded"
    assert total == pytest.approx(total_low, abs=1e-9)
    rows = decision_slices()
    assert obs[rows["p_stranded"]] >= 0.0 and obs[rows["risk_age"]] > 0.0  # after contact
    assert 0.0 < obs[rows["mission_used"]] < 1.0


@pytest.mark.sim
def test_gate_pays_the_run_up_with_the_first_decision() -> None:
    """No ridge, no detected contact: the gate never opens, the episode ends at the
    first step whatever the action, with the low-level forward return."""
    low = gym.make(paddysim.RIDGE_CROSSING_ID, ridge_height_m=0.0)
    low.reset(seed=0)
    total_low, n_low = 0.0, 0
    while True:
        _, r, te, tr, info_low = low.step(FORWARD)
        total_low, n_low = total_low + r, n_low + 1
        if te or tr:
            break
    env = gym.make(paddysim.RIDGE_DECISION_ID, ridge_height_m=0.0)
    env.reset(seed=0)
    _, r, terminated, truncated, info = env.step(BACK_OFF)  # too late: the episode is over
    assert not truncated
    assert terminated and info["end_reason"] == info_low["end_reason"] != ""
    assert r == pytest.approx(total_low, abs=1e-9) and info["env_steps"] == n_low


@pytest.mark.sim
def test_decision_env_backing_off_aborts_safely() -> None:
    from paddysim.envs.decision_task import make_decision_env

    env = make_decision_env(ridge_height_m=0.0, gate=False)
    env.reset(seed=0)
    _, r, terminated, truncated, info = env.step(BACK_OFF)  # at once: reverse, then stop
    assert terminated and not truncated and info["end_reason"] == "aborted"
    assert info["env_steps"] == 40 + 20  # 2 s of reverse, then the 1 s safe stop
    assert r < -20.0  # the abort cost and the reverse drive's negative progress


def test_decision_env_refuses_to_drop_its_observation_options() -> None:
    from paddysim.envs.decision_task import make_decision_env

    with pytest.raises(ValueError, match="RidgeDecision-v0 fixes"):
        make_decision_env(history=1)


def test_params_replace_keeps_threshold_monotone_in_the_back_off_length() -> None:
    p = RidgeCrossingParams()
    short = back_off_values(p, RidgeParams(), 1.0).threshold
    long = back_off_values(replace(p), RidgeParams(), 3.0).threshold
    assert short < long  # a longer reverse drive costs more progress


@pytest.mark.sim
def test_imu_only_decision_env_drops_the_wheel_rows() -> None:
    from paddysim.envs.decision_task import WHEEL_FEATURES, feature_names

    env = gym.make(paddysim.RIDGE_DECISION_ID, wheels=False, ridge_height_m=0.06)
    obs, _ = env.reset(seed=3)
    names = feature_names(wheels=False)
    assert obs.shape == (len(names),) == (N_FEATURES - len(WHEEL_FEATURES),)
    assert not set(WHEEL_FEATURES) & set(names)
    assert not env.unwrapped.params.proprioception
    rows = decision_slices(wheels=False)
    assert obs[rows["p_stranded"]] >= 0.0  # the gate opened: the IMU-only risk estimate
