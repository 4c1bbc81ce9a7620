"""Identify and tune the detector on simulated trials; write the "paddysim" profile and the
held-out tables of docs/detector.md.

Seeds (disjoint, docs/detector.md "Tuning protocol"): training 10000-19999 (identification,
every fitted or tuned value), validation 20000-29999 (choices between tuned candidates: the
fast classifier's regularisation and alarm logic), test 30000-39999 (the held-out tables,
looked at once).  Half of the training, validation and test trials use perturbed physics
(``Randomization(perturb=True)``) when the simulator offers it.

1. Identify the drive and pitch model by maximum likelihood of the EKF innovations on
   no-obstacle training trials (``detector.estimation.identify``), with the gyro's pitch rate.
2. Tune that gyro-aided filter's process noise for the paper's rule, then per mother wavelet
   the rule's peak and drop thresholds and its timing refinement (training trials): method
   ``paper-gyro`` (``tune_filter``, ``tune_rule``).
2b. The paper's own two-accelerometer filter (method ``paper``, :func:`tune_paper_filter`):
   its noise by the paper's Fig. 7(a) criterion on the 0 mm training trials
   (``choose_paper_noise``), then its rule per wavelet tuned on training trials, with
   q_beta chosen on validation trials (``tune_paper_rule``).
3. One threshold per baseline; the clock's delay: the median contact delay after motor
   start (training trials).
4. Fit the logistic classifier (``detector.decision.logistic``) on training trials; choose its L2
   weight, alarm threshold, confirmation count and re-arm time on validation trials.
5. Score every method on the test trials, nominal and perturbed, per height; write the
   profile (with the physics fingerprint) and the tables into docs/detector.md.

    python experiments/tune_detector.py [--workers 1] [--cache DIR] [--out PROFILE] [--docs MD]

The procedures live in :mod:`paddysim.studies.tuning` (this script parses the arguments,
calls them and writes the outputs).

``--wheel`` tunes only the wheel-aware online method (``wheel-logistic``) on the cached
training trials, chooses on validation (:mod:`paddysim.studies.tuning.wheel`), writes the
profile's ``wheel_features`` and ``wheel_logistic`` sections (every other section as it
was: IMU-only recordings keep their detections bit for bit) and scores it once, beside the
clock and ``logistic``, on its fresh test block (seed blocks ``wheel_detector_test_*``);
the tables go to docs/notes/detector.md.

``--paper-levers`` runs only the paper rule's two levers on the cached training
and validation trials (``tune_paper_levers``: the guard that follows the cone of
influence, per-event thresholds), rewrites only the profile's ``paper_filter`` section and
scores the choice once on the fresh test block ``test_paper_levers`` (src/paddysim/seeds.py).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from detector.profiles import load_profile, profile_to_dict, save_profile
from paddysim.studies.tuning.figure import plot_held_out
from paddysim.studies.tuning.study import RunTrials, tune_levers, tune_profile
from paddysim.studies.tuning.tables import LEVER_DOCS, write_docs
from paddysim.studies.tuning.trials import simulate
from paddysim.trial.cache import CACHE_DIR
from paddysim.trial.provenance import TracesChanged, physics_fingerprint, refingerprint

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "img" / "detector_heldout.png"


def _runner(args: argparse.Namespace) -> RunTrials:
    """Simulates (or loads from ``--cache``) a named set of trials with ``--workers``."""
    return lambda name, specs: simulate(specs, args.workers, args.cache, name)


def run_paper_levers(args: argparse.Namespace) -> None:
    """``--paper-levers``: tune the two levers on the cached training trials, choose on
    validation, write the profile's ``paper_filter`` section only (every other section as
    it was), score the chosen rule once on the fresh test block and write its generated
    block into the docs."""
    out = tune_levers(load_profile(args.out), _runner(args), perturb=not args.no_perturb)
    save_profile(out.profile, args.out)
    print(out.block)
    write_docs(args.docs, out.block, LEVER_DOCS, "The paper's rule: guard and per-event thresholds")
    print(f"wrote {args.out} and {args.docs}")


WHEEL_DOCS = (
    "<!-- tune_detector: wheel-aware detector (generated) -->",
    "<!-- tune_detector: wheel-aware detector end -->",
)


def run_wheel(args: argparse.Namespace) -> None:
    """``--wheel``: tune the wheel-aware method, write its two profile sections, score it
    once on its test block and write the generated tables into the notes."""
    from paddysim.studies.tuning.trials import wheel_test_specs
    from paddysim.studies.tuning.wheel import (
        WHEEL_ROWS,
        brief,
        tune_wheel,
        wheel_held_out,
        wheel_markdown,
        wheel_trial_sets,
    )

    before = profile_to_dict(load_profile(args.out))
    sets = wheel_trial_sets(args.cache)
    features, params, record = tune_wheel(sets["training"], sets["validation"])
    profile = load_profile(args.out)
    profile = replace(profile, wheel_features=features, wheel_logistic=params)
    test = simulate(wheel_test_specs(), args.workers, args.cache, "test (wheel)")
    rows = (*WHEEL_ROWS, *args.wheel_compare)
    results = wheel_held_out(profile, test, rows)
    overall = ("all", "nominal", "perturbed")
    record["held_out"] = {k: brief(v) for k, v in results.items() if k.split("/")[1] in overall}
    record["test_seeds"] = [min(t.seed for t in test), max(t.seed for t in test)]
    profile = replace(profile, provenance={**profile.provenance, "wheel_logistic": record})
    after = profile_to_dict(profile)
    changed = sorted(k for k in after if after[k] != before.get(k))
    assert set(changed) <= {"wheel_features", "wheel_logistic", "provenance"}, changed
    save_profile(profile, args.out)
    block = wheel_markdown(results, test)
    print(block)
    write_docs(
        args.wheel_docs,
        WHEEL_DOCS[0] + "\n\n" + block + "\n\n" + WHEEL_DOCS[1],
        WHEEL_DOCS,
        "The wheel-aware online detector: held-out scores (generated)",
    )
    print(f"wrote {args.out} and {args.wheel_docs}")


def run_tuning(args: argparse.Namespace) -> None:
    """The whole study: tune, write the profile (keeping its risk section), the docs
    block and the figure."""
    t0 = time.perf_counter()
    fingerprint = physics_fingerprint()
    perturb = not args.no_perturb
    print(f"physics fingerprint {fingerprint}; perturbed trials: {perturb}")
    out = tune_profile(_runner(args), args.cache, fingerprint, perturb=perturb)
    print(out.block)
    profile = out.profile
    if args.out.is_file():  # the risk section is experiments/train_risk.py's: keep it
        profile = replace(profile, risk=load_profile(args.out).risk)
    save_profile(profile, args.out)
    write_docs(args.docs, out.block)
    plot_held_out(profile.provenance["held_out"]["scores"], FIGURE)
    assert profile_to_dict(profile)["name"] == "paddysim"
    print(f"wrote {args.out} and {args.docs} ({time.perf_counter() - t0:.0f} s)")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--cache", type=Path, default=ROOT / CACHE_DIR)
    ap.add_argument(
        "--out", type=Path, default=ROOT / "src" / "detector" / "profiles" / "paddysim.json"
    )
    ap.add_argument("--docs", type=Path, default=ROOT / "docs" / "detector.md")
    ap.add_argument("--no-perturb", action="store_true", help="nominal physics only")
    ap.add_argument(
        "--refingerprint",
        action="store_true",
        help="only re-fingerprint --out after a change that keeps the reference traces identical",
    )
    ap.add_argument("--plot-only", action="store_true", help=f"only redraw {FIGURE.name}")
    ap.add_argument(
        "--paper-levers",
        action="store_true",
        help="only tune the paper rule's guard and per-event thresholds (issue 20), score them "
        "on their test block and rewrite the profile's paper_filter section",
    )
    ap.add_argument(
        "--wheel",
        action="store_true",
        help="only tune the wheel-aware online method, score it on its test block and write "
        "the profile's wheel_features and wheel_logistic sections",
    )
    ap.add_argument(
        "--wheel-compare",
        nargs="*",
        default=[],
        metavar="METHOD",
        help="with --wheel: further registered methods scored beside it",
    )
    ap.add_argument("--wheel-docs", type=Path, default=ROOT / "docs" / "notes" / "detector.md")
    args = ap.parse_args(argv)
    try:
        if args.wheel:
            run_wheel(args)
        elif args.paper_levers:
            run_paper_levers(args)
        elif args.refingerprint:
            fingerprint, digest = refingerprint(args.out)
            print(f"{args.out}: fingerprint {fingerprint}, trace digest {digest}")
        elif args.plot_only:
            scores = load_profile(args.out).provenance["held_out"]["scores"]
            print(f"wrote {plot_held_out(scores, FIGURE)}")
        else:
            run_tuning(args)
    except (TracesChanged, ValueError) as exc:
        raise SystemExit(str(exc)) from None


if __name__ == "__main__":
    main()
