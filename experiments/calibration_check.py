"""Check the ridge calibration on one seed block: stranding per height at the paper's layout
against the paper's bands, and at 50 mm per drawn run-up band.

Runs two sweeps with ``paddysim sweep`` (resumable: a rerun with the same ``--out`` only
finishes what is missing), then prints the tables and writes them as Markdown and JSON
beside the sweeps:

    python experiments/calibration_check.py --seed 73000 --trials 40 --band-trials 90 \\
        --out experiments/results/calibration_check

* ``OUT/paper``: heights 30, 40, 50, 55, 60 mm, ``--trials`` each, the paper's 0.30 m
  run-up, sweep seed ``--seed``;
* ``OUT/run_up``: 50 mm, ``--band-trials`` trials with run-ups drawn in 0.10-0.80 m, sweep
  seed ``--seed + 1``.

Seed blocks (``paddysim.seeds``): ``calibration`` (72000-72999) is where the parameters
are chosen, ``calibration_check`` (73000-73999) where they are checked once.  Exit 0 when
every band holds, 1 when one misses (the table says which), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import paddysim  # noqa: F401  (first: the OpenBLAS kernels the traces are tuned with)
from detector.fileio import atomic_path
from paddysim.cli import main as paddysim_main
from paddysim.physics.params import PAPER_RUN_UP_M, RUN_UP_RANGE_M
from paddysim.seeds import seed_range
from paddysim.studies.calibration import (
    STRANDING_BANDS,
    band_table,
    by_height,
    by_run_up_band,
    height_table,
    verdict,
)
from paddysim.sweep.directory import MANIFEST_FILE
from paddysim.sweep.manifest import read_manifest
from paddysim.sweep.plan import MM_PER_M

PAPER_RUN_UP_MM = f"{PAPER_RUN_UP_M * MM_PER_M:g}"
DRAWN_RUN_UP_MM = ",".join(f"{x * MM_PER_M:g}" for x in RUN_UP_RANGE_M)
BAND_HEIGHT_MM = 50.0


def _sweep(out: Path, heights: str, trials: int, seed: int, run_up: str, workers: int) -> int:
    argv = ["sweep", "--out", str(out), "--heights", heights, "--trials", str(trials)]
    argv += ["--seed", str(seed), "--run-up", run_up, "--workers", str(workers)]
    return paddysim_main(argv)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=seed_range("calibration_check").first)
    ap.add_argument("--trials", type=int, default=40, help="trials per height, paper layout")
    ap.add_argument("--band-trials", type=int, default=90, help="50 mm trials, drawn run-ups")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True, help="directory of the two sweeps")
    args = ap.parse_args(argv)
    if args.trials < 1 or args.band_trials < 0:
        print("calibration_check: --trials must be >= 1 and --band-trials >= 0", file=sys.stderr)
        return 2
    heights = ",".join(f"{h:g}" for h in STRANDING_BANDS)
    rc = _sweep(args.out / "paper", heights, args.trials, args.seed, PAPER_RUN_UP_MM, args.workers)
    if rc == 0 and args.band_trials:
        rc = _sweep(
            args.out / "run_up", f"{BAND_HEIGHT_MM:g}", args.band_trials, args.seed + 1,
            DRAWN_RUN_UP_MM, args.workers,
        )  # fmt: skip
    if rc != 0:
        return rc
    heights_rows = by_height(read_manifest(args.out / "paper" / MANIFEST_FILE))
    bands = []
    if args.band_trials:
        bands = by_run_up_band(read_manifest(args.out / "run_up" / MANIFEST_FILE), BAND_HEIGHT_MM)
    v = verdict(heights_rows)
    text = [
        f"Paper layout (0.30 m run-up), sweep seed {args.seed}:",
        "",
        height_table(heights_rows),
        "",
        f"Neither stranded nor cleared at 30-60 mm: {v.neither} of {v.trials}.",
    ]
    if bands:
        text += ["", f"{BAND_HEIGHT_MM:g} mm, drawn run-ups, sweep seed {args.seed + 1}:", ""]
        text.append(band_table(bands))
    report = "\n".join(text) + "\n"
    print(report, end="")
    record = {
        "seed": args.seed,
        "heights": [asdict(r) for r in heights_rows],
        "run_up_bands": [asdict(r) for r in bands],
        "verdict": {"heights": {f"{h:g}": ok for h, ok in v.heights.items()}, "all": v.all_hold},
    }
    for name, body in (
        ("calibration.md", report),
        ("calibration.json", json.dumps(record, indent=1)),
    ):
        with atomic_path(args.out / name) as tmp:
            Path(tmp).write_text(body, encoding="utf-8")
    return 0 if v.all_hold else 1


if __name__ == "__main__":
    sys.exit(main())
