"""Where a 50 mm trial's time goes, as ``paddysim simulate`` runs it: the physics
(``mj_step``), our per-step Python, the MCAP write; several trials, the median.

Times are the process's CPU time (``time.thread_time``: the trial is single-threaded),
which on a shared machine varies much less than wall time; the wall time is printed
too.  ``--src`` (repeatable) runs the same measurement on other source trees (e.g. an
older commit's ``src`` from ``git archive``), one process each, interleaved, so that the
trees are compared under the same load.

Real-time factor = simulated s / CPU s.  The target (issue 31) is >= 60 as ``simulate``
runs the trial; the floor is ``mj_step`` alone: simulated s / mj_step CPU s.

``--numpy`` also runs each tree with ``PADDYSIM_COMPILED=0`` (the numpy forms instead of
the ``fast`` extra's compiled kernels; a row ``... numpy``).

    python experiments/bench_trial_cost.py [--repeat 5] [--height 50] [--src DIR ...] [--numpy]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PARTS = ("mj_step", "run", "write", "total", "wall")


def measure(height_mm: float, seed: int) -> dict[str, float]:
    """One trial (the default schedule, run-up drawn from the seed): CPU s of mj_step, of
    the whole run (physics and our Python, outcome included), of the MCAP write; wall s."""
    import mujoco

    import paddysim.physics.simulator as simmod
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.mcap_file import write_trial_mcap
    from paddysim.trial.run import run_trial

    spent = [0.0]
    real = mujoco.mj_step

    def timed(*args):  # type: ignore[no-untyped-def]
        t = time.thread_time()
        real(*args)
        spent[0] += time.thread_time() - t

    cfg = TrialConfig(height_m=height_mm * 1e-3)
    simmod.mujoco.mj_step = timed  # type: ignore[attr-defined]
    try:
        w0, c0 = time.perf_counter(), time.thread_time()
        result = run_trial(cfg, seed)
        c1 = time.thread_time()
    finally:
        simmod.mujoco.mj_step = real  # type: ignore[attr-defined]
    with tempfile.TemporaryDirectory(prefix="bench_trial_") as tmp:
        write_trial_mcap(Path(tmp) / "t.mcap", result)
        c2, w2 = time.thread_time(), time.perf_counter()
    return {
        "mj_step": spent[0],
        "run": c1 - c0,
        "write": c2 - c1,
        "total": c2 - c0,
        "wall": w2 - w0,
        "duration": result.summary.duration_s,
    }


def _child(args: argparse.Namespace) -> None:
    measure(args.height, args.seed)  # warm-up: imports, numba's cache, the first model build
    print(json.dumps(measure(args.height, args.seed)))


def _run_child(src: Path, compiled: bool, args: argparse.Namespace) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--child", f"--height={args.height}", f"--seed={args.seed}"]
    env = {**os.environ, "PYTHONPATH": str(src), "PADDYSIM_COMPILED": "1" if compiled else "0"}
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="trials per tree (default 5)")
    ap.add_argument("--height", type=float, default=50.0, help="ridge height, mm (default 50)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--src", type=Path, action="append", help="source tree(s) to time")
    ap.add_argument("--numpy", action="store_true", help="also without the compiled kernels")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args)
        return
    variants = [(src, True) for src in args.src or [SRC]]
    if args.numpy:
        variants += [(src, False) for src, _ in variants]
    load0 = os.getloadavg()[0]
    runs: dict[str, list[dict[str, float]]] = {}
    for _ in range(args.repeat):
        for src, compiled in variants:  # interleaved: every tree under the same load
            name = str(src)[-34:] + ("" if compiled else " numpy")
            runs.setdefault(name, []).append(_run_child(src, compiled, args))
    load1 = os.getloadavg()[0]
    print(
        f"{args.height:g} mm trial, seed {args.seed}, {args.repeat} runs per tree (one process "
        f"each), load average {load0:.2f} -> {load1:.2f} on {os.cpu_count()} cpus"
    )
    print(
        f"{'tree':40s} {'sim s':>6s} {'mj_step':>8s} {'python':>7s} {'write':>6s} {'total':>6s}"
        f" {'RTF cpu':>7s} {'floor':>6s} {'wall':>6s} {'RTF wall':>8s}"
    )
    for src, rows in runs.items():
        med = {k: statistics.median(r[k] for r in rows) for k in PARTS}
        d = rows[0]["duration"]
        print(
            f"{src[-40:]:40s} {d:6.1f} {med['mj_step']:8.3f} {med['run'] - med['mj_step']:7.3f} "
            f"{med['write']:6.3f} {med['total']:6.3f} {d / med['total']:7.1f} "
            f"{d / med['mj_step']:6.1f} {med['wall']:6.2f} {d / med['wall']:8.1f}"
        )


if __name__ == "__main__":
    main()
