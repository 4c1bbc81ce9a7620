"""Risk-triggered back-off against full forward, always-avoid and the oracle.

The scripted policy drives full forward; when the env's newest stranding-risk estimate
(``info["p_stranded"]``, detector features on) exceeds a threshold it reverses at full
speed for ``back_off_s`` (default 2 s) and stops.  The threshold and the reverse duration
are chosen on training seeds (60000.., heights from the env's default range) from
``--thresholds`` x ``--back-offs`` by mean return, then the chosen
policy is scored once on held-out seeds (50000..) beside full forward, always-avoid
(privileged: back off at the first true contact) and the oracle (per episode the better
of those two).  Writes ``--out``/risk_policy.{md,json}.

    python experiments/risk_policy.py [--train-episodes 30] [--eval-episodes 50]
        [--thresholds 0.45 0.5 ...] [--back-offs 2.0 ...]

The procedure is :func:`paddysim.studies.policy.risk_policy_study`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym

import paddysim
from detector.fileio import atomic_path
from paddysim.envs.policies import BACK_OFF_S
from paddysim.studies.policy import RISK_THRESHOLDS, risk_policy_md, risk_policy_study


def main(argv: list[str] | None = None) -> int:
    """Tune the threshold on training seeds, score on held-out seeds, write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--thresholds", type=float, nargs="+", default=list(RISK_THRESHOLDS))
    ap.add_argument(
        "--back-offs", type=float, nargs="+", default=[BACK_OFF_S], help="s of reverse (grid)"
    )
    ap.add_argument("--train-episodes", type=int, default=30)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/risk_policy"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    env = gym.make(paddysim.RIDGE_CROSSING_ID, detector_features=True)
    doc = risk_policy_study(
        env, args.thresholds, args.back_offs, args.train_episodes, args.eval_episodes
    )
    md = risk_policy_md(doc, args.eval_episodes)
    print(md)
    with atomic_path(args.out / "risk_policy.md") as tmp:
        tmp.write_text(md + "\n")
    with atomic_path(args.out / "risk_policy.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1))
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
