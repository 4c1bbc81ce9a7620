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

The procedure is :mod:`paddysim.studies.ppo`.
"""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path
from typing import Any

from paddysim.studies.ppo import (
    EVAL_SEED,
    TRAIN_EVAL_SEED,
    PPOConfig,
    evaluate_and_write,
    load_run,
    replot,
    train_and_save,
    validate_checkpoints,
)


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
    cfg = PPOConfig(**{f.name: getattr(args, f.name) for f in fields(PPOConfig)})
    if args.replot:
        print(replot(cfg))
        return 0
    if args.validate_checkpoints:
        return validate_checkpoints(cfg)
    episodes: list[tuple[int, float, str]] = []
    ppo = None
    meta: dict[str, Any] = {"args": {k: str(v) for k, v in vars(args).items()}}
    if args.load:
        ppo, episodes = load_run(cfg, meta)
    elif not args.eval_only:
        ppo, episodes = train_and_save(cfg, meta)
    evaluate_and_write(cfg, ppo, episodes, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
