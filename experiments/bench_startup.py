"""Benchmark the command line's start-up: whole processes, several runs, the median.

Times ``paddysim --version``, ``paddysim --help`` and each subcommand's ``--help`` as
``python -m paddysim ...`` processes (this checkout's sources first on the path), next to
``python -c pass`` (the interpreter alone) and ``python -c "import mujoco, numpy"`` (what
any trial needs), all in one run so that the machine's load is the same for each.

Targets (issue 31): ``--version`` <= 0.3 s, ``simulate --help`` <= 0.6 s (wall).  Wall
times on a shared machine vary with the other processes: the load average is printed
with them, and each process's CPU time (user + system, ``getrusage``), which varies less.

    python experiments/bench_startup.py [--runs 7] [--src DIR --src DIR ...] [--json]

``--src`` (repeatable) times other source trees side by side, runs interleaved (e.g. an
older commit's ``src`` from ``git archive``): one column each.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: (label, interpreter arguments) of each timed process.
CASES: tuple[tuple[str, list[str]], ...] = (
    ("python -c pass", ["-c", "pass"]),
    ("import mujoco, numpy", ["-c", "import mujoco, numpy"]),
    ("paddysim --version", ["-m", "paddysim", "--version"]),
    ("paddysim simulate --help", ["-m", "paddysim", "simulate", "--help"]),
    ("paddysim replicate --help", ["-m", "paddysim", "replicate", "--help"]),
    ("paddysim sweep --help", ["-m", "paddysim", "sweep", "--help"]),
    ("paddysim detect --help", ["-m", "paddysim", "detect", "--help"]),
    ("paddysim score --help", ["-m", "paddysim", "score", "--help"]),
    ("paddysim --help", ["-m", "paddysim", "--help"]),
)
TARGETS_S = {"paddysim --version": 0.3, "paddysim simulate --help": 0.6}


def time_process(args: list[str], src: Path) -> tuple[float, float]:
    """Wall time and CPU time (user + system; s) of one ``python args`` process with
    ``src`` first on the path (its children, e.g. ``git describe``, included)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, stdout=subprocess.DEVNULL, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per command (default 7)")
    ap.add_argument("--src", type=Path, action="append", help="source tree(s) to time")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    srcs = args.src or [SRC]
    load_before = os.getloadavg()[0]
    times: dict[str, dict[str, list[tuple[float, float]]]] = {str(s): {} for s in srcs}
    for label, argv in CASES:
        for _ in range(args.runs):
            for src in srcs:  # interleaved: the trees see the same load
                times[str(src)].setdefault(label, []).append(time_process(argv, src))
    load_after = os.getloadavg()[0]
    medians = {
        src: {
            label: (statistics.median(w for w, _ in t), statistics.median(c for _, c in t))
            for label, t in per.items()
        }
        for src, per in times.items()
    }
    if args.json:
        print(json.dumps({"median_wall_cpu_s": medians, "load": [load_before, load_after]}))
        return
    print(
        f"{args.runs} runs each, load average {load_before:.2f} -> {load_after:.2f}, "
        f"{os.cpu_count()} cpus; wall and CPU (user + system) s per process, medians"
    )
    for src, per in medians.items():
        print(f"\nsources: {src}")
        _table(per)


def _table(medians: dict[str, tuple[float, float]]) -> None:
    print(f"{'command':28s} {'wall s':>7s} {'cpu s':>6s}  target (wall)")
    for label, (wall, cpu) in medians.items():
        target = TARGETS_S.get(label)
        verdict = (
            "" if target is None else f"<= {target:g} s {'met' if wall <= target else 'MISSED'}"
        )
        print(f"{label:28s} {wall:7.3f} {cpu:6.3f}  {verdict}")


if __name__ == "__main__":
    main()
