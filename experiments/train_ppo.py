"""Train a Stable-Baselines3 PPO agent on paddysim/RidgeCrossing-v0; evaluate it beside the
scripted policies and the oracle on held-out seeds.

Training: reset seeds 60000+ (the env/PPO training range), heights from the env's
default range (0-70 mm), observation ``history`` IMU samples (default 20 = 1 s), obs and
reward normalised by SB3's ``VecNormalize``, a wall-clock budget (``--budget-min``),
torch on one thread.  ``--actions discrete`` (default) gives PPO the three commands the
scripted policies use (forward, reverse, stop on both wheels; ``ThreeCommands``), so it
explores the push-or-back-off decision instead of steering; ``box`` keeps the env's
continuous wheel commands; ``decision`` gives it one choice every ``--every`` env steps,
keep going or back off and stop (``paddysim.envs.decision_actions.BackOffMacro``,
initialised near full forward by ``--p-back-off``); ``--detector-features`` adds the env's
detector features and
p_stranded to the observation.  Training is bounded by ``--max-steps`` env steps and the
wall budget; both, and the CPU time, go into results.json.  Evaluation: reset seeds
50000.. (held-out, never trained on), the
same episodes for every policy (one seed = one episode, whatever the observation
options): PPO (deterministic), full forward, always-avoid (privileged: back off at the
first true contact), detector-triggered back-off, risk-triggered back-off (when the env
exposes ``info["p_stranded"]``; ``risk_policy.py``), and the oracle (per episode the
better of full forward and always-avoid).

Outputs in ``--out``: ``learning_curve.png`` (episode returns over training steps with
the evaluation means of the scripted policies), ``results.json``, ``results.md`` (the
table for docs/env.md), ``ppo.zip`` + ``vecnormalize.pkl``.

    python experiments/train_ppo.py [--budget-min 30] [--history 20] [--eval-episodes 50]
    python experiments/train_ppo.py --actions decision --detector-features --out DIR
    python experiments/train_ppo.py --eval-only --out experiments/results/ppo_scripted
    python experiments/train_ppo.py --load --scripted-from experiments/results/ppo_scripted
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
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

TRAIN_SEED = 60000  # env/PPO training seeds (docs/env.md)
EVAL_SEED = 50000  # held-out evaluation seeds
TRAIN_EVAL_SEED = 61000  # training-range seeds for comparing configurations
#: ``--actions discrete``: the three commands a back-off policy needs (both wheels).
COMMANDS = np.array([[1.0, 1.0], [-1.0, -1.0], [0.0, 0.0]])  # forward, reverse, stop


class ThreeCommands(gym.ActionWrapper):
    """Discrete(3) actions: forward, reverse, stop (the scripted policies' alphabet)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(len(COMMANDS))

    def action(self, action: Any) -> np.ndarray:
        return COMMANDS[int(action)]


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env's observation options of this configuration."""
    return {
        "history": args.history,
        "detector_features": args.detector_features,
        "proprioception": args.proprioception,
    }


def _make_train_env(args: argparse.Namespace, n_envs: int, seed: int):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    def factory() -> gym.Env:
        env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(args))
        if args.actions == "discrete":
            env = ThreeCommands(env)
        elif args.actions == "decision":
            env = BackOffMacro(env, every=args.every)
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


def train(args: argparse.Namespace):
    """Train PPO within the budget.

    Returns (model, VecNormalize, episodes, PPO timesteps, env steps, wall s, CPU s).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(
        _make_train_env(args, args.n_envs, TRAIN_SEED),
        gamma=args.gamma,
        clip_obs=10.0,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        gamma=args.gamma,
        gae_lambda=0.95,
        learning_rate=3e-4,
        ent_coef=0.0,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    if args.actions == "decision" and args.p_back_off > 0.0:
        set_forward_bias(model, args.p_back_off)

    def checkpoint(env_steps: int) -> None:
        d = args.out / f"checkpoint_{env_steps:08d}"
        d.mkdir(parents=True, exist_ok=True)
        model.save(d / "ppo.zip")
        venv.save(str(d / "vecnormalize.pkl"))

    budget = _Budget(args.budget_min * 60.0, args.max_steps, checkpoint, args.checkpoint_min * 60.0)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=10 * args.max_steps, callback=budget.callback)
    budget.bar.close()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    model.episode_lengths = budget.lengths  # type: ignore[attr-defined]
    return model, venv, budget.episodes, model.num_timesteps, budget.env_steps, wall, cpu


def _load(args: argparse.Namespace) -> tuple[Policy, dict[str, Any]]:
    """The saved PPO policy of ``--out`` and the saved results (training episodes)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    where = args.out / args.checkpoint if args.checkpoint else args.out
    venv = VecNormalize.load(str(where / "vecnormalize.pkl"), _make_train_env(args, 1, TRAIN_SEED))
    venv.training = False
    model = PPO.load(where / "ppo.zip", device="cpu")
    path = args.out / "results.json"
    saved = json.loads(path.read_text()) if path.exists() else {}
    return ppo_policy(model, venv, args), saved


def ppo_policy(model, venv, args: argparse.Namespace) -> Policy:
    """Deterministic PPO actions on VecNormalize-normalised observations."""
    if args.actions == "decision":
        return decision_policy(model, venv, args.every)
    discrete = args.actions == "discrete"

    def policy(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)
        if discrete:
            return COMMANDS[int(action[0])]
        return np.clip(action[0], -1.0, 1.0)

    return policy


def evaluate(policy: Policy, env: gym.Env, seeds: list[int], name: str) -> list[tuple[float, str]]:
    """(return, end reason) per held-out seed."""
    return [run_episode(env, policy, s) for s in tqdm(seeds, desc=name, mininterval=10.0)]


def evaluate_all(args: argparse.Namespace, ppo: Policy | None) -> dict[str, dict[str, Any]]:
    """Every policy on the same held-out seeds; the oracle from forward and avoid."""
    seeds = list(range(args.eval_seed, args.eval_seed + args.eval_episodes))
    out: dict[str, dict[str, Any]] = {}
    if ppo is not None:
        env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(args))
        out["ppo"] = summarize(evaluate(ppo, env, seeds, "ppo"))
    if args.scripted_from is not None:  # the same seeds' scripted rows, evaluated once
        saved = json.loads((args.scripted_from / "results.json").read_text())["results"]
        out.update({k: v for k, v in saved.items() if k != "ppo"})
        return out
    if args.ppo_only:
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


def evaluate_training_seeds(
    args: argparse.Namespace, ppo: Policy | None
) -> dict[str, dict[str, Any]]:
    """PPO and full forward on training-range reset seeds (for choosing a configuration)."""
    seeds = list(range(args.train_eval_seed, args.train_eval_seed + args.train_eval_episodes))
    env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(args))
    out = {"forward": summarize(evaluate(lambda o, i: FORWARD, env, seeds, "forward (train)"))}
    if ppo is not None:
        out["ppo"] = summarize(evaluate(ppo, env, seeds, "ppo (train)"))
    return out


def validate_checkpoints(args: argparse.Namespace) -> int:
    """PPO's final model and each checkpoint on the validation seeds; the best by mean."""
    from detector.fileio import atomic_path

    n = args.train_eval_episodes or 50
    args.train_eval_episodes = n
    names = [*sorted(d.name for d in args.out.glob("checkpoint_*") if d.is_dir()), ""]
    seeds = list(range(args.train_eval_seed, args.train_eval_seed + n))
    env = gym.make(paddysim.RIDGE_CROSSING_ID, **_env_kwargs(args))
    scores: dict[str, dict[str, Any]] = {}
    for name in names:
        args.checkpoint = name
        policy, _ = _load(args)
        label = name or "final"
        scores[label] = summarize(evaluate(policy, env, seeds, label))
        print(f"{label}: {scores[label]['mean']:.1f} +- {scores[label]['sem']:.1f}")
    best = max(scores, key=lambda k: scores[k]["mean"])
    print(f"best on seeds {seeds[0]}-{seeds[-1]}: {best}")
    with atomic_path(args.out / "validation.json") as tmp:
        tmp.write_text(
            json.dumps(
                {"seeds": f"{seeds[0]}-{seeds[-1]}", "best": best, "scores": scores}, indent=1
            )
        )
    return 0


def table(results: dict[str, dict[str, Any]], n: int) -> str:
    """Markdown table of the evaluation."""
    lines = [
        f"| policy | mean return ({n} held-out episodes) | +- s.e. | episode ends |",
        "|---|---|---|---|",
    ]
    for name, r in results.items():
        ends = ", ".join(f"{k} {v}" for k, v in r["ends"].items())
        lines.append(f"| {name} | {r['mean']:.1f} | {r['sem']:.1f} | {ends} |")
    return "\n".join(lines)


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


def main(argv: list[str] | None = None) -> int:
    """Train, evaluate, write the figure and tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-min", type=float, default=30.0, help="training wall budget, min")
    ap.add_argument("--max-steps", type=int, default=2_000_000, help="training step cap")
    ap.add_argument("--history", type=int, default=20, help="IMU samples per observation")
    ap.add_argument("--n-envs", type=int, default=4, help="envs in the (in-process) VecEnv")
    ap.add_argument("--n-steps", type=int, default=512, help="PPO rollout steps per env")
    ap.add_argument("--batch-size", type=int, default=256, help="PPO minibatch")
    ap.add_argument("--gamma", type=float, default=0.995)
    ap.add_argument(
        "--actions",
        choices=("discrete", "box", "decision"),
        default="discrete",
        help="discrete: forward/reverse/stop (ThreeCommands); box: the env's 2 wheel commands; "
        "decision: keep going / back off and stop (paddysim.envs.decision_actions.BackOffMacro)",
    )
    ap.add_argument("--every", type=int, default=5, help="decision: env steps per decision")
    ap.add_argument(
        "--p-back-off",
        type=float,
        default=0.03,
        help="decision: initial P(back off) per decision (0: SB3's default init, 0.5)",
    )
    ap.add_argument(
        "--detector-features", action="store_true", help="env detector_features=True (PPO obs)"
    )
    ap.add_argument(
        "--proprioception",
        action="store_true",
        help="env proprioception=True (wheel encoder speed and motor current in the PPO obs)",
    )
    ap.add_argument(
        "--checkpoint-min",
        type=float,
        default=0.0,
        help="save a checkpoint (DIR/checkpoint_<env steps>) every this many wall minutes",
    )
    ap.add_argument(
        "--checkpoint",
        default="",
        help="with --load: evaluate DIR/CHECKPOINT instead of the final model",
    )
    ap.add_argument("--eval-seed", type=int, default=EVAL_SEED, help="first held-out reset seed")
    ap.add_argument(
        "--train-eval-seed",
        type=int,
        default=TRAIN_EVAL_SEED,
        help="first training-range reset seed of --train-eval-episodes",
    )
    ap.add_argument(
        "--train-eval-episodes",
        type=int,
        default=0,
        help="also evaluate PPO and full forward on training seeds 61000.. (to compare configs)",
    )
    ap.add_argument(
        "--scripted-from",
        type=Path,
        default=None,
        help="take the scripted/oracle rows from DIR/results.json (same held-out seeds)",
    )
    ap.add_argument("--seed", type=int, default=0, help="PPO's own seed (network, sampling)")
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/ppo"))
    ap.add_argument("--eval-only", action="store_true", help="skip PPO: scripted policies only")
    ap.add_argument(
        "--ppo-only",
        action="store_true",
        help="evaluate only PPO (the scripted policies later, e.g. with --load)",
    )
    ap.add_argument("--replot", action="store_true", help="redraw the figure from results.json")
    ap.add_argument(
        "--validate-checkpoints",
        action="store_true",
        help="score the final model and every checkpoint of --out on the training-range "
        "seeds --train-eval-seed.. (--train-eval-episodes) and write validation.json",
    )
    ap.add_argument(
        "--load",
        action="store_true",
        help="evaluate the saved ppo.zip + vecnormalize.pkl in --out instead of training",
    )
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        saved = json.loads((args.out / "results.json").read_text())
        episodes_saved = [tuple(e) for e in saved["training_episodes"]]
        plot_curve(args.out / "learning_curve.png", episodes_saved, saved["results"])
        md = by_height(saved["results"], args.eval_episodes, args.eval_seed)
        print(md)
        (args.out / "results_by_height.md").write_text(md + "\n")
        return 0
    if args.validate_checkpoints:
        return validate_checkpoints(args)
    episodes: list[tuple[int, float, str]] = []
    ppo = None
    meta: dict[str, Any] = {"args": {k: str(v) for k, v in vars(args).items()}}
    if args.load:
        ppo, saved = _load(args)
        episodes = [tuple(e) for e in saved.get("training_episodes", [])]
        keys = (
            "train_steps",
            "train_env_steps",
            "train_wall_s",
            "train_cpu_s",
            "train_episodes",
            "training_episode_lengths",
            "training_seed_eval",
        )
        meta.update({k: saved[k] for k in keys if k in saved})
    elif not args.eval_only:
        model, venv, episodes, steps, env_steps, wall, cpu = train(args)
        model.save(args.out / "ppo.zip")
        venv.save(str(args.out / "vecnormalize.pkl"))
        venv.training = False
        ppo = ppo_policy(model, venv, args)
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
        # saved now, so that --load keeps the training record if the evaluation is cut off
        (args.out / "results.json").write_text(
            json.dumps({**meta, "results": {}, "training_episodes": episodes}, indent=1)
        )
    if args.train_eval_episodes:
        meta["training_seed_eval"] = evaluate_training_seeds(args, ppo)
        for k, v in meta["training_seed_eval"].items():
            print(f"training seeds {TRAIN_EVAL_SEED}..: {k} {v['mean']:.1f} +- {v['sem']:.1f}")
    results = evaluate_all(args, ppo)
    md = table(results, args.eval_episodes)
    print(md)
    (args.out / "results.md").write_text(md + "\n")
    md_h = by_height(results, args.eval_episodes, args.eval_seed)
    print(md_h)
    (args.out / "results_by_height.md").write_text(md_h + "\n")
    meta["results"] = results
    meta["training_episodes"] = episodes
    (args.out / "results.json").write_text(json.dumps(meta, indent=1))
    plot_curve(args.out / "learning_curve.png", episodes, results)
    print(f"wrote {args.out}/learning_curve.png, results.md, results.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
