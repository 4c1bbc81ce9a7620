"""Train a Stable-Baselines3 PPO agent on paddysim/RidgeCrossing-v0 and evaluate it beside
the scripted policies and the oracle on held-out seeds.

Training (:func:`train`): reset seeds 60000+ (the env/PPO training range), observation
``history`` IMU samples, obs and reward normalised by SB3's ``VecNormalize``, bounded by
a wall-clock budget and an env-step cap (:class:`_Budget`), torch on one thread; the
action alphabets are :class:`ThreeCommands`, the env's box, or one decision every
``every`` env steps (:class:`paddysim.envs.decision_actions.BackOffMacro`).  Evaluation
(:func:`evaluate_all`): the same held-out episodes for every policy; the tables
(:func:`table`, :func:`by_height`) and the learning curve (:func:`plot_curve`).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
from detector.fileio import atomic_path
from paddysim.envs.decision_actions import BackOffMacro, decision_policy, set_forward_bias
from paddysim.envs.policies import (
    FORWARD,
    Policy,
    band_table,
    episode_heights_mm,
    run_episode,
    scripted_policies,
    summarize,
)
from paddysim.markdown import md_table

TRAIN_SEED = 60000  # env/PPO training seeds (docs/env.md)
EVAL_SEED = 50000  # held-out evaluation seeds
TRAIN_EVAL_SEED = 61000  # training-range seeds for comparing configurations
#: ``--actions discrete``: the three commands a back-off policy needs (both wheels).
COMMANDS = np.array([[1.0, 1.0], [-1.0, -1.0], [0.0, 0.0]])  # forward, reverse, stop


@dataclass(frozen=True)
class PPOConfig:
    """The options of one PPO run (``experiments/train_ppo.py``'s, same names).

    Attributes:
        out: the run's directory (ppo.zip, vecnormalize.pkl, results, checkpoints).
        history: IMU samples per observation.
        detector_features, proprioception: the env's observation options.
        actions: "discrete" (ThreeCommands), "box" (the env's) or "decision" (BackOffMacro).
        every: decision: env steps per decision.
        p_back_off: decision: initial P(back off) per decision (0: SB3's default init).
        n_envs, n_steps, batch_size, gamma, seed: PPO's (in-process VecEnv of n_envs).
        budget_min: training wall budget, min; max_steps: training step cap (env steps).
        checkpoint_min: minutes of wall time between checkpoints (0: none).
        checkpoint: with --load: the checkpoint directory to evaluate ("" = final).
        eval_seed, eval_episodes: the held-out reset seeds.
        train_eval_seed, train_eval_episodes: training-range seeds to compare configs.
        scripted_from: take the scripted/oracle rows from this run's results.json.
        ppo_only: evaluate only PPO.
    """

    out: Path
    history: int = 20
    detector_features: bool = False
    proprioception: bool = False
    actions: str = "discrete"
    every: int = 5
    p_back_off: float = 0.03
    n_envs: int = 4
    n_steps: int = 512
    batch_size: int = 256
    gamma: float = 0.995
    seed: int = 0
    budget_min: float = 30.0
    max_steps: int = 2_000_000
    checkpoint_min: float = 0.0
    checkpoint: str = ""
    eval_seed: int = EVAL_SEED
    eval_episodes: int = 50
    train_eval_seed: int = TRAIN_EVAL_SEED
    train_eval_episodes: int = 0
    scripted_from: Path | None = None
    ppo_only: bool = False


class ThreeCommands(gym.ActionWrapper):
    """Discrete(3) actions: forward, reverse, stop (the scripted policies' alphabet)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(len(COMMANDS))

    def action(self, action: Any) -> np.ndarray:
        return COMMANDS[int(action)]


def _env_kwargs(cfg: PPOConfig) -> dict[str, Any]:
    """The env's observation options of this configuration."""
    return {
        "history": cfg.history,
        "detector_features": cfg.detector_features,
        "proprioception": cfg.proprioception,
    }


def _make_train_env(cfg: PPOConfig, n_envs: int, seed: int):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    def factory() -> gym.Env:
        env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(cfg))
        if cfg.actions == "discrete":
            env = ThreeCommands(env)
        elif cfg.actions == "decision":
            env = BackOffMacro(env, every=cfg.every)
        return Monitor(env, info_keywords=("end_reason",))

    venv = DummyVecEnv([factory] * n_envs)
    venv.seed(seed)
    return venv


class _Budget:
    """SB3 callback: records finished episodes, shows progress, stops at the wall budget
    or after ``total_steps`` env steps (a decision-level action counts its env steps)."""

    def __init__(
        self,
        budget_s: float,
        total_steps: int,
        checkpoint: Any = None,
        checkpoint_s: float = 0.0,
    ) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self

        class Callback(BaseCallback):
            def _on_step(self) -> bool:
                return outer.on_step(self.num_timesteps, self.locals.get("infos", []))

            def _on_rollout_end(self) -> None:
                outer.on_rollout_end()

        self.callback = Callback()
        self.t0 = time.perf_counter()
        self.budget_s = budget_s
        self.total_steps = total_steps
        self.episodes: list[tuple[int, float, str]] = []  # (env steps, return, end reason)
        self.bar = tqdm(total=total_steps, unit="step", mininterval=10.0)
        self.lengths: list[int] = []
        self.env_steps = 0  # env steps (= PPO timesteps unless actions are decisions)
        self._calls = 0
        self.checkpoint = checkpoint  # called with the env steps so far, or None
        self.checkpoint_s = checkpoint_s  # s of wall time between checkpoints (0: none)
        self._next_checkpoint = checkpoint_s

    def on_rollout_end(self) -> None:
        """Save a checkpoint when its wall-time mark has passed (between PPO updates)."""
        if self.checkpoint is None or self.checkpoint_s <= 0.0:
            return
        if time.perf_counter() - self.t0 >= self._next_checkpoint:
            self.checkpoint(self.env_steps)
            self._next_checkpoint += self.checkpoint_s

    def on_step(self, steps: int, infos: list[dict[str, Any]]) -> bool:
        n = sum(int(info.get("env_steps", 1)) for info in infos)
        self.env_steps += n
        self._calls += 1
        for info in infos:
            ep = info.get("episode")
            if ep is not None:
                self.episodes.append(
                    (self.env_steps, float(ep["r"]), str(info.get("end_reason", "")))
                )
                self.lengths.append(int(ep["l"]))  # PPO steps (decisions) of the episode
        self.bar.update(n)
        if self.episodes and self._calls % 256 == 0:
            recent = [r for _, r, _ in self.episodes[-50:]]
            self.bar.set_postfix(ep=len(self.episodes), ret50=f"{np.mean(recent):.1f}")
        wall_ok = time.perf_counter() - self.t0 < self.budget_s
        return wall_ok and self.env_steps < self.total_steps


def train(cfg: PPOConfig):
    """Train PPO within the budget.

    Returns (model, VecNormalize, episodes, PPO timesteps, env steps, wall s, CPU s).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(
        _make_train_env(cfg, cfg.n_envs, TRAIN_SEED),
        gamma=cfg.gamma,
        clip_obs=10.0,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        gamma=cfg.gamma,
        gae_lambda=0.95,
        learning_rate=3e-4,
        ent_coef=0.0,
        policy_kwargs={"net_arch": [128, 128]},
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )
    if cfg.actions == "decision" and cfg.p_back_off > 0.0:
        set_forward_bias(model, cfg.p_back_off)

    def checkpoint(env_steps: int) -> None:
        d = cfg.out / f"checkpoint_{env_steps:08d}"
        d.mkdir(parents=True, exist_ok=True)
        model.save(d / "ppo.zip")
        venv.save(str(d / "vecnormalize.pkl"))

    budget = _Budget(cfg.budget_min * 60.0, cfg.max_steps, checkpoint, cfg.checkpoint_min * 60.0)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=10 * cfg.max_steps, callback=budget.callback)
    budget.bar.close()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    model.episode_lengths = budget.lengths  # type: ignore[attr-defined]
    return model, venv, budget.episodes, model.num_timesteps, budget.env_steps, wall, cpu


def _load(cfg: PPOConfig) -> tuple[Policy, dict[str, Any]]:
    """The saved PPO policy of ``--out`` and the saved results (training episodes)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    where = cfg.out / cfg.checkpoint if cfg.checkpoint else cfg.out
    venv = VecNormalize.load(str(where / "vecnormalize.pkl"), _make_train_env(cfg, 1, TRAIN_SEED))
    venv.training = False
    model = PPO.load(where / "ppo.zip", device="cpu")
    path = cfg.out / "results.json"
    saved = json.loads(path.read_text()) if path.exists() else {}
    return ppo_policy(model, venv, cfg), saved


def ppo_policy(model, venv, cfg: PPOConfig) -> Policy:
    """Deterministic PPO actions on VecNormalize-normalised observations."""
    if cfg.actions == "decision":
        return decision_policy(model, venv, cfg.every)
    discrete = cfg.actions == "discrete"

    def policy(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        if discrete:
            return COMMANDS[int(action[0])]
        return np.clip(action[0], -1.0, 1.0)

    return policy


def evaluate(policy: Policy, env: gym.Env, seeds: list[int], name: str) -> list[tuple[float, str]]:
    """(return, end reason) per held-out seed."""
    return [run_episode(env, policy, s) for s in tqdm(seeds, desc=name, mininterval=10.0)]


def evaluate_all(cfg: PPOConfig, ppo: Policy | None) -> dict[str, dict[str, Any]]:
    """Every policy on the same held-out seeds; the oracle from forward and avoid."""
    seeds = list(range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes))
    out: dict[str, dict[str, Any]] = {}
    if ppo is not None:
        env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(cfg))
        out["ppo"] = summarize(evaluate(ppo, env, seeds, "ppo"))
    if cfg.scripted_from is not None:  # the same seeds' scripted rows, evaluated once
        saved = json.loads((cfg.scripted_from / "results.json").read_text())["results"]
        out.update({k: v for k, v in saved.items() if k != "ppo"})
        return out
    if cfg.ppo_only:
        return out
    env = gym.make(paddysim.RIDGE_CROSSING_ID, detector_features=True)
    policies = scripted_policies()
    try:
        from paddysim.envs.policies import risk_back_off

        policies["risk"] = risk_back_off()
    except ImportError:
        pass
    raw: dict[str, list[tuple[float, str]]] = {}
    for name, pol in policies.items():
        try:
            raw[name] = evaluate(pol, env, seeds, name)
        except KeyError as exc:  # the env has no p_stranded (no risk estimator yet)
            print(f"{name}: skipped ({exc})", file=sys.stderr)
            continue
        out[name] = summarize(raw[name])
    if "forward" not in raw or "avoid" not in raw:
        return out
    oracle = [
        max(f, a, key=lambda x: x[0]) for f, a in zip(raw["forward"], raw["avoid"], strict=True)
    ]
    out["oracle"] = summarize(oracle)
    return out


def evaluate_training_seeds(cfg: PPOConfig, ppo: Policy | None) -> dict[str, dict[str, Any]]:
    """PPO and full forward on training-range reset seeds (for choosing a configuration)."""
    seeds = list(range(cfg.train_eval_seed, cfg.train_eval_seed + cfg.train_eval_episodes))
    env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(cfg))
    out = {"forward": summarize(evaluate(lambda o, i: FORWARD, env, seeds, "forward (train)"))}
    if ppo is not None:
        out["ppo"] = summarize(evaluate(ppo, env, seeds, "ppo (train)"))
    return out


def validate_checkpoints(cfg: PPOConfig) -> int:
    """PPO's final model and each checkpoint on the validation seeds; the best by mean."""
    n = cfg.train_eval_episodes or 50
    names = [*sorted(d.name for d in cfg.out.glob("checkpoint_*") if d.is_dir()), ""]
    seeds = list(range(cfg.train_eval_seed, cfg.train_eval_seed + n))
    env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(cfg))
    scores: dict[str, dict[str, Any]] = {}
    for name in names:
        policy, _ = _load(replace(cfg, checkpoint=name))
        label = name or "final"
        scores[label] = summarize(evaluate(policy, env, seeds, label))
        print(f"{label}: {scores[label]['mean']:.1f} +- {scores[label]['sem']:.1f}")
    best = max(scores, key=lambda k: scores[k]["mean"])
    print(f"best on seeds {seeds[0]}-{seeds[-1]}: {best}")
    with atomic_path(cfg.out / "validation.json") as tmp:
        tmp.write_text(
            json.dumps(
                {"seeds": f"{seeds[0]}-{seeds[-1]}", "best": best, "scores": scores}, indent=1
            )
        )
    return 0


def table(results: dict[str, dict[str, Any]], n: int) -> str:
    """Markdown table of the evaluation."""
    header = ("policy", f"mean return ({n} held-out episodes)", "+- s.e.", "episode ends")
    rows = []
    for name, r in results.items():
        ends = ", ".join(f"{k} {v}" for k, v in r["ends"].items())
        rows.append([name, f"{r['mean']:.1f}", f"{r['sem']:.1f}", ends])
    return md_table(header, rows)


def by_height(results: dict[str, dict[str, Any]], n: int, seed0: int = EVAL_SEED) -> str:
    """Mean return per height band of the held-out episodes (heights from their seeds)."""
    heights = episode_heights_mm(range(seed0, seed0 + n))
    return band_table({name: r["returns"] for name, r in results.items()}, heights)


def plot_curve(path: Path, episodes: list[tuple[int, float, str]], results: dict[str, Any]) -> None:
    """Learning curve: episode return over training steps, rolling mean, eval references."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    if episodes:
        steps = np.array([s for s, _, _ in episodes])
        rets = np.array([r for _, r, _ in episodes])
        ax.plot(steps, rets, ".", ms=2, alpha=0.3, color="0.5", label="training episode")
        k = min(50, rets.size)
        roll = np.convolve(rets, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1 :], roll, color="k", label=f"rolling mean ({k} episodes)")
    refs = (
        ("forward", "--", "C0"),
        ("avoid", ":", "C1"),
        ("oracle", "-.", "C2"),
        ("ppo", "-", "C3"),
    )
    for name, style, colour in refs:
        if name in results:
            ax.axhline(
                results[name]["mean"], ls=style, lw=1.2, color=colour, label=f"{name} (held-out)"
            )
    ax.set_xlabel("training env steps")
    ax.set_ylabel("episode return")
    ax.set_title("PPO on paddysim/RidgeCrossing-v0 (heights 0-70 mm)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -- the steps of a run -----------------------------------------------------------------


def replot(cfg: PPOConfig) -> str:
    """Redraw the learning curve from the run's results.json and rewrite the per-height
    table; returns that table."""
    saved = json.loads((cfg.out / "results.json").read_text())
    episodes_saved = [tuple(e) for e in saved["training_episodes"]]
    plot_curve(cfg.out / "learning_curve.png", episodes_saved, saved["results"])
    md = by_height(saved["results"], cfg.eval_episodes, cfg.eval_seed)
    (cfg.out / "results_by_height.md").write_text(md + "\n")
    return md


#: What a --load run keeps of the saved results.
SAVED_KEYS = (
    "train_steps",
    "train_env_steps",
    "train_wall_s",
    "train_cpu_s",
    "train_episodes",
    "training_episode_lengths",
    "training_seed_eval",
)


def load_run(cfg: PPOConfig, meta: dict[str, Any]) -> tuple[Policy, list[tuple[int, float, str]]]:
    """The saved policy and training episodes of ``cfg.out``; ``meta`` gets the saved
    training record."""
    ppo, saved = _load(cfg)
    episodes = [tuple(e) for e in saved.get("training_episodes", [])]
    meta.update({k: saved[k] for k in SAVED_KEYS if k in saved})
    return ppo, episodes


def train_and_save(
    cfg: PPOConfig, meta: dict[str, Any]
) -> tuple[Policy, list[tuple[int, float, str]]]:
    """Train, save the model and its normalisation into ``cfg.out`` and a first
    results.json (so that --load keeps the training record if the evaluation is cut off);
    ``meta`` gets the training record."""
    model, venv, episodes, steps, env_steps, wall, cpu = train(cfg)
    model.save(cfg.out / "ppo.zip")
    venv.save(str(cfg.out / "vecnormalize.pkl"))
    venv.training = False
    ppo = ppo_policy(model, venv, cfg)
    meta.update(
        train_steps=steps,
        train_env_steps=env_steps,
        train_wall_s=wall,
        train_cpu_s=cpu,
        train_episodes=len(episodes),
        training_episode_lengths=model.episode_lengths,
    )
    print(
        f"PPO: {steps} PPO steps ({env_steps} env steps), {len(episodes)} episodes in "
        f"{wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU"
    )
    (cfg.out / "results.json").write_text(
        json.dumps({**meta, "results": {}, "training_episodes": episodes}, indent=1)
    )
    return ppo, episodes


def evaluate_and_write(
    cfg: PPOConfig,
    ppo: Policy | None,
    episodes: list[tuple[int, float, str]],
    meta: dict[str, Any],
) -> None:
    """The training-seed comparison (when asked), the held-out evaluation, its tables
    (results.md, results_by_height.md), results.json and the learning curve."""
    if cfg.train_eval_episodes:
        meta["training_seed_eval"] = evaluate_training_seeds(cfg, ppo)
        for k, v in meta["training_seed_eval"].items():
            print(f"training seeds {TRAIN_EVAL_SEED}..: {k} {v['mean']:.1f} +- {v['sem']:.1f}")
    results = evaluate_all(cfg, ppo)
    md = table(results, cfg.eval_episodes)
    print(md)
    (cfg.out / "results.md").write_text(md + "\n")
    md_h = by_height(results, cfg.eval_episodes, cfg.eval_seed)
    print(md_h)
    (cfg.out / "results_by_height.md").write_text(md_h + "\n")
    meta["results"] = results
    meta["training_episodes"] = episodes
    (cfg.out / "results.json").write_text(json.dumps(meta, indent=1))
    plot_curve(cfg.out / "learning_curve.png", episodes, results)
    print(f"wrote {cfg.out}/learning_curve.png, results.md, results.json")
