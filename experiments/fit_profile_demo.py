"""Does a profile fitted to a robot beat the default one on that robot? (issue 27 item 3)

A perturbed robot (:data:`ROBOT`: IMU mounted 2 deg rolled and 2.9 deg pitched, motors
at 80 % speed, IMU noise x2; everything else nominal) drives freely on three flat
trials (training seeds): ``paddysim fit-profile`` fits a profile to them.  Then the
same robot meets ridges on fresh trials (test seeds, 0, 50, 60 mm x N), scored with
``paddysim score --json`` under the default ``paddysim`` profile and the fitted one.

    python experiments/fit_profile_demo.py --out runs/fit_demo [--trials 4]

Writes ``<out>/free*.mcap``, ``<out>/test/*.mcap``, ``<out>/myrobot.json`` and
``<out>/result.json`` (both score tables); prints the comparison.  About 6 minutes on
2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
from pathlib import Path

from paddysim.cli import main
from paddysim.physics.perturbation import Perturbation, apply_perturbation
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.trial.run import simulate_to_file

#: The robot of the demonstration: fixed model errors (nominal where not named).
ROBOT = Perturbation(
    ridge_strength=1.0,
    bed_timeconst=1.0,
    bed_friction=1.0,
    water_depth_m=0.05,
    imu_roll_rad=0.035,
    imu_pitch_rad=0.05,
    motor_speed=0.8,
    imu_noise=2.0,
)
#: Free-driving trials for the fit: training seeds (offset 8950 of the range, unused
#: by the tuning rounds, docs/detector.md).
FIT_SEEDS = range(seed_range("training").first + 8_950, seed_range("training").first + 8_953)
#: Ridge trials for the comparison: test seeds (offset 8950 of the range, unused so far).
TEST_FIRST = seed_range("test").first + 8_950
HEIGHTS_MM = (0.0, 50.0, 60.0)
RUNS = (("paper,paper-gyro,cusum", "offline"), ("logistic", "online"))


def _trial(height_mm: float, seed: int, path: Path) -> None:
    if not path.is_file():
        config = apply_perturbation(TrialConfig(height_m=height_mm * 1e-3), ROBOT)
        simulate_to_file(config, seed, path)


def _score(files: list[str], profile: str) -> list[dict]:
    rows = []
    for methods, mode in RUNS:
        buf = io.StringIO()
        argv = ["score", *files, "--profile", profile, "--method", methods, "--mode", mode]
        with contextlib.redirect_stdout(buf):
            main([*argv, "--json", "--workers", "2"])
        rows += json.loads(buf.getvalue())["methods"]
    return rows


def main_demo() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--trials", type=int, default=4, help="test trials per height")
    args = ap.parse_args()
    out: Path = args.out
    (out / "test").mkdir(parents=True, exist_ok=True)
    fit_files = []
    for k, seed in enumerate(FIT_SEEDS):
        path = out / f"free{k}.mcap"
        _trial(0.0, seed, path)
        fit_files.append(str(path))
    test_files = []
    for i, h in enumerate(HEIGHTS_MM):
        for k in range(args.trials):
            path = out / "test" / f"h{h:g}_{k}.mcap"
            _trial(h, TEST_FIRST + 100 * i + k, path)
            test_files.append(str(path))
    fitted = out / "myrobot.json"
    assert main(["fit-profile", *fit_files, "--out", str(fitted)]) == 0
    result = {
        "robot": ROBOT.to_dict(),
        "fit_seeds": list(FIT_SEEDS),
        "test_seeds_first": TEST_FIRST,
        "default": _score(test_files, "paddysim"),
        "fitted": _score(test_files, str(fitted)),
    }
    (out / "result.json").write_text(json.dumps(result, indent=2))
    keys = ("detection_rate", "false_alarms_per_trial", "abs_error_median_s", "latency_median_s")
    print(f"{'method':>12} {'mode':>7} {'profile':>8} " + " ".join(f"{k:>22}" for k in keys))
    for d, f in zip(result["default"], result["fitted"], strict=True):
        for name, row in (("default", d), ("fitted", f)):
            cells = " ".join(
                f"{'-' if row[k] is None else format(row[k], '.3f'):>22}" for k in keys
            )
            print(f"{row['method']:>12} {row['mode']:>7} {name:>8} {cells}")


if __name__ == "__main__":
    main_demo()
