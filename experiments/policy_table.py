"""Every back-off policy of paddysim/RidgeCrossing-v0 on fresh held-out seeds, with and without
the wheel channels: full forward, always-avoid, the oracle, a clock
back-off (the null baseline), the paper-rule detector back-off, the risk-triggered back-off
(IMU-only and with ``proprioception=True``) and trained PPO stopping rules.

Every policy here drives full forward until a trigger fires, then reverses at full speed
for ``back_off_s`` and stops (``paddysim.envs.policies.back_off_policy``; PPO's
decision-level policies, ``paddysim.envs.decision_actions.decision_policy``, are of the
same kind).  So one full-forward episode per seed and observation configuration tells
every trigger's step, and only the
back-off that follows is simulated again per distinct (trigger step, back-off time); the
returns are those of running each policy from the reset (a test checks it against
``run_episode``).

* ``--stage tune``: the clock's back-off time and the risk thresholds (IMU-only and
  with wheels), each with the reverse duration, chosen on training seeds
  (``--train-seed``, env_training) by mean return; writes ``tuning.json``.
* ``--stage validate --ppo NAME=DIR``: every checkpoint of a ``train_ppo.py`` run and its
  final model on validation seeds (``--validate-seed``, 61000-61049 of env_training);
  writes ``DIR/validation.json`` with the best.
* ``--stage eval``: the chosen policies once on the held-out seeds (``--eval-seed``,
  env_held_out_wheels 50300-50399); ``--groups`` picks the rows (scripted, wheels, ppo);
  writes ``eval_<group>.json``.
* ``--stage table``: merges the eval files into ``policy_table.md`` and
  ``policy_table.png``.

    python experiments/policy_table.py --stage tune
    python experiments/policy_table.py --stage validate --ppo ppo=experiments/results/ppo18_x
    python experiments/policy_table.py --stage eval --groups scripted wheels \\
        --ppo ppo=experiments/results/ppo18_x
    python experiments/policy_table.py --stage table

The procedure is :mod:`paddysim.studies.policy`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import fields
from pathlib import Path

from detector.fileio import atomic_path
from paddysim.studies.policy import (
    BACK_OFFS,
    CLOCK_TIMES,
    HELD_OUT,
    HELD_OUT_BLOCKS,
    THRESHOLDS,
    TRAIN_SEED,
    VALIDATE_SEED,
    PolicyStudy,
    evaluate,
    merge_tuning,
    table,
    tune,
    validate,
)


def _ppo_arg(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not name or not Path(path).is_dir():
        raise argparse.ArgumentTypeError(f"expected NAME=DIR with an existing DIR, got {text!r}")
    return name, Path(path)


def main(argv: list[str] | None = None) -> int:
    """Run one stage (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", choices=("tune", "validate", "eval", "table"), required=True)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/policy18"))
    ap.add_argument("--tune", nargs="+", default=["clock", "risk_imu", "risk_wheels", "current"])
    ap.add_argument("--groups", nargs="+", default=["scripted", "wheels"])
    ap.add_argument("--ppo", type=_ppo_arg, action="append", default=[], help="NAME=DIR")
    ap.add_argument("--thresholds", type=float, nargs="+", default=list(THRESHOLDS))
    ap.add_argument("--back-offs", type=float, nargs="+", default=list(BACK_OFFS))
    ap.add_argument("--clock-times", type=float, nargs="+", default=list(CLOCK_TIMES))
    ap.add_argument("--train-seed", type=int, default=TRAIN_SEED)
    ap.add_argument("--train-episodes", type=int, default=30)
    ap.add_argument("--validate-seed", type=int, default=VALIDATE_SEED)
    ap.add_argument("--validate-episodes", type=int, default=50)
    ap.add_argument("--eval-seed", type=int, default=HELD_OUT.first)
    ap.add_argument("--eval-episodes", type=int, default=HELD_OUT.last - HELD_OUT.first + 1)
    args = ap.parse_args(argv)
    last = args.eval_seed + args.eval_episodes - 1
    if not any(args.eval_seed in b and last in b for b in HELD_OUT_BLOCKS):
        where = " or ".join(f"{b.first}-{b.last}" for b in HELD_OUT_BLOCKS)
        print(f"error: held-out seeds must lie in {where}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    study = PolicyStudy(**{f.name: getattr(args, f.name) for f in fields(PolicyStudy)})
    t0 = time.perf_counter()
    if args.stage == "tune":
        path = args.out / "tuning.json"
        new = tune(study)
        old = json.loads(path.read_text()) if path.exists() else {}  # read after: runs in parallel
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(merge_tuning(new, old), indent=1))
    elif args.stage == "validate":
        if not args.ppo:
            print("error: --stage validate needs --ppo NAME=DIR", file=sys.stderr)
            return 2
        for name, path in args.ppo:
            res = validate(study, name, path)
            with atomic_path(path / "validation.json") as tmp:
                tmp.write_text(json.dumps(res, indent=1))
    elif args.stage == "eval":
        for group in args.groups:
            res = evaluate(study, group)
            tag = "_".join([group, *(name for name, _ in args.ppo)]) if group == "ppo" else group
            with atomic_path(args.out / f"eval_{tag}.json") as tmp:
                tmp.write_text(json.dumps(res, indent=1))
    else:
        print(table(study))
    print(f"{args.stage}: {time.perf_counter() - t0:.0f} s wall", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
