"""Learning-curve statistics of ``train_ppo.py`` runs (for docs/env.md's PPO section).

For each ``results.json`` given: training steps, wall and CPU time, episodes, mean
episode length (env steps; decisions for ``--actions decision``), the mean training
return over windows of the run (where the curve plateaus), the end reasons of the last
300 training episodes, and the held-out and training-seed evaluations.

    python experiments/ppo_curve_stats.py experiments/results/ppo*/results.json
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

#: Fractions of the run's env steps at which the windows end.
WINDOWS = (0.1, 0.25, 0.5, 0.75, 1.0)


def stats(path: Path) -> str:
    """A short text report of one run."""
    d = json.loads(path.read_text())
    ep = d.get("training_episodes", [])
    lines = [f"## {path.parent.name}"]
    a = d.get("args", {})
    config = f"config: actions {a.get('actions')} history {a.get('history')}"
    if a.get("actions") == "decision":
        config += f" every {a.get('every')} p_back_off {a.get('p_back_off')}"
    config += f" detector_features {a.get('detector_features', 'False')}"
    lines.append(config)
    env_steps = d.get("train_env_steps", d.get("train_steps"))
    cpu = d.get("train_cpu_s")
    lines.append(
        f"PPO steps {d.get('train_steps')}, env steps {env_steps}, "
        f"wall {d.get('train_wall_s', 0) / 60:.1f} min, "
        + (f"CPU {cpu / 60:.1f} min, " if cpu else "CPU not recorded, ")
        + f"episodes {d.get('train_episodes')}"
    )
    if ep and env_steps:
        steps = np.array([e[0] for e in ep], dtype=float)
        ret = np.array([e[1] for e in ep])
        lines.append(f"mean env steps per episode {env_steps / len(ep):.0f}")
        lengths = d.get("training_episode_lengths")
        if lengths:
            lines.append(f"mean PPO steps (decisions) per episode {np.mean(lengths):.1f}")
        lo = 0.0
        cells = []
        for f in WINDOWS:
            m = (steps > lo * steps[-1]) & (steps <= f * steps[-1])
            if m.any():
                cells.append(f"{lo:.0%}-{f:.0%}: {ret[m].mean():.1f} ({int(m.sum())} ep)")
            lo = f
        lines.append("training return by part of the run: " + "; ".join(cells))
        ends = Counter(e[2] for e in ep[-300:])
        lines.append(
            "last 300 training episodes end: " + ", ".join(f"{k} {v}" for k, v in ends.items())
        )
    for key, label in (("results", "held-out 50000.."), ("training_seed_eval", "train 61000..")):
        for name, r in d.get(key, {}).items():
            lines.append(f"{label}: {name} {r['mean']:.1f} +- {r['sem']:.1f} {r['ends']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the report of every run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, nargs="+")
    args = ap.parse_args(argv)
    print("\n\n".join(stats(p) for p in args.results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
