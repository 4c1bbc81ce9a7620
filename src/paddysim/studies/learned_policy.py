"""Train PPO on ``paddysim/RidgeDecision-v0`` and export it for numpy-only inference.

Training leaves the run-up's rewards out of the first decision's reward
(``pay_run_up=False``: no action changes them, so no ranking of policies changes; it only
removes their spread, docs/env.md) and adds them back to every recorded episode return.

:func:`train` runs Stable-Baselines3 PPO (the ``rl`` extra) on the decision-level task
(:mod:`paddysim.envs.decision_task`) with reset seeds from the registry's
``policy_training`` block, observations and rewards normalised by ``VecNormalize``, torch
on one thread, within an env-step cap and a wall budget; it records every training
episode (env steps so far, return, end) for the learning curve.  :func:`export_policy`
turns the trained network and its normaliser into a :class:`paddysim.envs.mlp_policy.
MlpPolicy` (numpy), checked to act as the SB3 model does.  Reproducible: the same
:class:`TrainConfig` gives the same weights (SB3's seed, the env seeds, one thread).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from paddysim import RIDGE_DECISION_ID
from paddysim.envs.decision_actions import set_forward_bias
from paddysim.envs.mlp_policy import MlpPolicy
from paddysim.seeds import seed_range


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """One run on the decision-level task.  Defaults: the configuration the pilots chose
    (docs/notes/env.md "Learned policies": of PPO at learning rate 3e-4 / 5e-4 / 1e-3 and
    DQN, PPO at 1e-3 with entropy 0.01 was the one whose training return still rose).

    Attributes:
        seed: SB3's seed (network init, sampling) and the offset of the run's reset seeds.
        max_env_steps: stop after this many env steps (0.05 s each; a decision counts
            the env steps it covers).
        budget_min: stop after this much wall time, min.
        n_envs: envs in one process (``DummyVecEnv``).
        n_steps: decisions per env per update; batch_size, n_epochs, gamma, gae_lambda,
            learning_rate, ent_coef, net_arch: PPO's.
        lr_schedule: "constant", or "linear": the learning rate falls linearly in the env
            steps taken, from ``learning_rate`` to 0 at ``max_env_steps`` (the usual PPO
            schedule; the policy at the end of the budget is then the settled one).
        p_back_off: initial P(back off) per decision (the head's bias; SB3's default
            init backs off within a second of nearly every episode).
        every: env steps per decision.
        algo: "ppo" (SB3's PPO) or "dqn" (SB3's DQN: replay, epsilon-greedy exploration
            from ``exploration_initial_eps`` to ``exploration_final_eps`` over the first
            ``exploration_decisions`` decisions; ``buffer_size``,
            ``learning_starts``, ``gradient_steps``, ``target_update_interval`` its own).
    """

    algo: str = "ppo"
    seed: int = 0
    max_env_steps: int = 800_000
    budget_min: float = 60.0
    n_envs: int = 4
    n_steps: int = 64
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    learning_rate: float = 1e-3
    lr_schedule: str = "linear"
    ent_coef: float = 0.01
    net_arch: tuple[int, ...] = (64, 64)
    p_back_off: float = 0.02
    every: int = 5
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    buffer_size: int = 50_000
    learning_starts: int = 500
    gradient_steps: int = 4
    target_update_interval: int = 250
    exploration_initial_eps: float = 0.1
    exploration_final_eps: float = 0.01
    exploration_decisions: int = 10_000


@dataclass
class TrainResult:
    """A finished run: the model and normaliser, the training episodes and the cost."""

    model: Any
    venv: Any
    episodes: list[tuple[int, float, str]]  # (env steps so far, return, end reason)
    env_steps: int
    decisions: int
    wall_s: float
    cpu_s: float


#: Reset seeds per training run in the ``policy_training`` block.
SEEDS_PER_RUN = 100


def reset_seed_base(seed: int) -> int:
    """First reset seed of training run ``seed`` (``policy_training`` block: run s takes
    first + 100 s ..; env i of the run is first reset with base + i, and its later
    episodes continue that env's ``np_random``).  ValueError past the block."""
    block = seed_range("policy_training")
    base = block.first + SEEDS_PER_RUN * seed
    if not (seed >= 0 and base + SEEDS_PER_RUN - 1 <= block.last):
        raise ValueError(f"training seed {seed} leaves the policy_training block")
    return base


def _make_venv(cfg: TrainConfig):
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    def factory() -> gym.Env:
        env = gym.make(RIDGE_DECISION_ID, every=cfg.every, pay_run_up=False, **cfg.env_kwargs)
        return Monitor(env, info_keywords=("end_reason",))

    venv = DummyVecEnv([factory] * cfg.n_envs)
    venv.seed(reset_seed_base(cfg.seed))  # env i resets from base + i, then + n_envs, ...
    return VecNormalize(venv, gamma=cfg.gamma, clip_obs=10.0)


class EnvStepSchedule:
    """The learning rate of ``cfg.lr_schedule`` as a function of the env steps taken
    (``steps``, set by the training callback), not of SB3's ``progress_remaining``: SB3
    counts decisions against ``learn()``'s nominal total, and a decision covers a varying
    number of env steps."""

    def __init__(self, cfg: TrainConfig) -> None:
        if cfg.lr_schedule not in ("constant", "linear"):
            raise ValueError(f"lr_schedule must be 'constant' or 'linear', got {cfg.lr_schedule!r}")
        self.start, self.cap, self.linear = (
            cfg.learning_rate,
            cfg.max_env_steps,
            cfg.lr_schedule == "linear",
        )
        self.steps = 0

    def __call__(self, _progress_remaining: float) -> float:
        if not self.linear:
            return self.start
        return self.start * max(0.0, 1.0 - self.steps / self.cap)


def _model(cfg: TrainConfig, venv: Any, lr: EnvStepSchedule) -> Any:
    """The SB3 model of ``cfg.algo`` on ``venv``, its learning rate ``lr`` (the training
    callback moves its ``steps``)."""
    from stable_baselines3 import DQN, PPO

    common = {
        "gamma": cfg.gamma,
        "learning_rate": lr,
        "policy_kwargs": {"net_arch": list(cfg.net_arch)},
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
    }
    if cfg.algo == "dqn":
        return DQN(
            "MlpPolicy",
            venv,
            buffer_size=cfg.buffer_size,
            learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size,
            train_freq=1,
            gradient_steps=cfg.gradient_steps,
            target_update_interval=cfg.target_update_interval,
            exploration_initial_eps=cfg.exploration_initial_eps,
            exploration_final_eps=cfg.exploration_final_eps,
            # SB3 counts the fraction of learn()'s total_timesteps (10 x the step cap)
            exploration_fraction=cfg.exploration_decisions / (10 * cfg.max_env_steps),
            **common,
        )
    if cfg.algo != "ppo":
        raise ValueError(f"algo must be 'ppo' or 'dqn', got {cfg.algo!r}")
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        gae_lambda=cfg.gae_lambda,
        ent_coef=cfg.ent_coef,
        **common,
    )
    if cfg.p_back_off > 0.0:
        set_forward_bias(model, cfg.p_back_off)
    return model


def train(cfg: TrainConfig) -> TrainResult:
    """Train PPO within ``cfg``'s step cap and wall budget (needs the ``rl`` extra)."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    venv = _make_venv(cfg)
    lr = EnvStepSchedule(cfg)
    model = _model(cfg, venv, lr)
    episodes: list[tuple[int, float, str]] = []
    counts = {"env_steps": 0}
    run_up: dict[int, float] = {}  # per env: run-up rewards of its current episode
    t0, c0 = time.perf_counter(), time.process_time()
    bar = tqdm(total=cfg.max_env_steps, unit="step", mininterval=10.0, desc=f"seed {cfg.seed}")

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            n = 0
            for i, info in enumerate(self.locals.get("infos", [])):
                n += int(info.get("env_steps", 1))
                run_up[i] = run_up.get(i, 0.0) + float(info.get("run_up_reward", 0.0))
                ep = info.get("episode")
                if ep is not None:  # the full return: the run-up's rewards added back
                    full = float(ep["r"]) + run_up.pop(i)
                    episodes.append((counts["env_steps"] + n, full, str(info.get("end_reason"))))
            counts["env_steps"] += n
            lr.steps = counts["env_steps"]
            bar.update(n)
            if episodes and self.n_calls % 64 == 0:
                recent = np.mean([r for _, r, _ in episodes[-100:]])
                bar.set_postfix(ep=len(episodes), ret100=f"{recent:.1f}")
            within = time.perf_counter() - t0 < cfg.budget_min * 60.0
            return within and counts["env_steps"] < cfg.max_env_steps

    model.learn(total_timesteps=10 * cfg.max_env_steps, callback=Progress())
    bar.close()
    return TrainResult(
        model=model,
        venv=venv,
        episodes=episodes,
        env_steps=counts["env_steps"],
        decisions=int(model.num_timesteps),
        wall_s=time.perf_counter() - t0,
        cpu_s=time.process_time() - c0,
    )


def export_policy(result: TrainResult, cfg: TrainConfig, **meta: Any) -> MlpPolicy:
    """The numpy :class:`MlpPolicy` of a trained run (its normaliser, policy layers and
    action head); ``meta`` is stored with it beside the config and the run's cost.
    RuntimeError when the network is not the tanh MLP this exports."""
    import torch

    model, venv = result.model, result.venv
    if cfg.algo == "dqn":  # q_net: Linear-ReLU ... Linear (the last is the head)
        modules = list(model.q_net.q_net)
        net, head, kind, activation = modules[:-1], modules[-1], torch.nn.ReLU, "relu"
    else:
        net = list(model.policy.mlp_extractor.policy_net)
        head, kind, activation = model.policy.action_net, torch.nn.Tanh, "tanh"
    layers = []
    linear = [m for m in net if isinstance(m, torch.nn.Linear)]
    acts = [m for m in net if not isinstance(m, torch.nn.Linear)]
    if not all(isinstance(a, kind) for a in acts) or len(acts) != len(linear):
        raise RuntimeError(f"cannot export {net}: expected Linear-{kind.__name__} layers")
    for m in linear:
        layers.append(
            (m.weight.detach().double().numpy().copy(), m.bias.detach().double().numpy().copy())
        )
    rms = venv.obs_rms
    out = MlpPolicy(
        obs_mean=np.asarray(rms.mean, dtype=np.float64).copy(),
        obs_var=np.asarray(rms.var, dtype=np.float64).copy(),
        clip_obs=float(venv.clip_obs),
        epsilon=float(venv.epsilon),
        layers=tuple(layers),
        head=(
            head.weight.detach().double().numpy().copy(),
            head.bias.detach().double().numpy().copy(),
        ),
        meta={
            "env_id": RIDGE_DECISION_ID,
            "config": {k: v for k, v in asdict(cfg).items()},
            "env_steps": result.env_steps,
            "decisions": result.decisions,
            "episodes": len(result.episodes),
            "wall_s": round(result.wall_s, 1),
            "cpu_s": round(result.cpu_s, 1),
            **meta,
        },
        activation=activation,
    )
    _check_export(out, model, venv)
    return out


def _check_export(policy: MlpPolicy, model: Any, venv: Any) -> None:
    """RuntimeError unless the numpy policy acts as the SB3 model on probe observations."""
    rng = np.random.default_rng(0)
    mean, sd = policy.obs_mean, np.sqrt(policy.obs_var) + 1e-6
    for _ in range(256):
        obs = mean + sd * rng.normal(size=mean.shape) * 2.0
        want, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        if int(want[0]) != policy.act(obs):
            raise RuntimeError("the exported numpy policy disagrees with the SB3 model")
