"""Benchmark: wall time of a sweep with the real simulator on 1 and 2 local workers.

    python3 experiments/bench_sweep.py                  # the paper preset, 18 s trials
    python3 experiments/bench_sweep.py --duration 4 --heights 0,50 --trials 2

Prints the wall time per worker count, the per-trial mean and the speed-up over one
worker.  Each run uses a fresh temporary directory (nothing is resumed).  Target (issue
17, 2-core machine): the 28-trial paper sweep on 2 workers in <= 10 s
(``--workers 2``).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from paddysim.errors import UsageError
from paddysim.sweep.plan import DEFAULT_DURATION_S, spec_from_options
from paddysim.sweep.run import run_sweep


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="s per trial")
    parser.add_argument("--heights", help="heights in mm (default: the paper preset)")
    parser.add_argument("--trials", type=int, help="trials per height")
    parser.add_argument("--workers", default="1,2", help="worker counts to compare")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    heights = None if args.heights is None else [float(h) for h in args.heights.split(",")]
    try:
        spec = spec_from_options(
            preset=None,
            heights_mm=heights,
            trials=args.trials,
            seed=args.seed,
            orientation="across",
            duration_s=args.duration,
        )
    except UsageError as exc:
        print(f"bench_sweep: {exc}", file=sys.stderr)
        return 2
    n_trials = len(spec.plans())
    counts = [int(w) for w in args.workers.split(",")]
    print(f"{n_trials} trials of {args.duration:g} s simulated, cpu_count={os.cpu_count()}")
    times: dict[int, float] = {}
    for workers in counts:
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            try:
                result = run_sweep(spec, Path(tmp) / "sweep", workers=workers, progress=False)
            except UsageError as exc:
                print(f"bench_sweep: {exc}", file=sys.stderr)
                return 2
        times[workers] = result.wall_s
        sim_s = sum(r.summary.wall_s for r in result.rows)
        print(
            f"workers={workers}: wall {result.wall_s:.1f} s, "
            f"{result.wall_s / n_trials:.2f} s per trial, summed trial time {sim_s:.1f} s, "
            f"{result.failed} failed"
        )
    base = times[counts[0]]
    for workers in counts[1:]:
        print(f"speed-up {counts[0]} -> {workers} workers: {base / times[workers]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
