"""The force round's held-out tables (docs/notes/detector.md) from its two score files.

The test block ``force_test_nominal`` / ``force_test_perturbed`` (34850-34899 /
39850-39899; ``paddysim.studies.force_trials``) was scored once, per physics, with

    paddysim score TEST/*[!_p].mcap --mode online --method clock,logistic,wheel-dob --json
    paddysim score TEST/*_p.mcap    --mode online --method clock,logistic,wheel-dob --json

into ``experiments/results/force_observer/test_score_{nominal,perturbed}.json``; this
script prints the tables (``paddysim.markdown.md_table``) of those files.

    python experiments/report_force_observer.py
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from paddysim.markdown import md_table

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "experiments" / "results" / "force_observer"
PHYSICS = ("nominal", "perturbed")
ESTIMATORS = ("force_observer", "ekf", "speed_aided_ekf")


def _f(x: Any, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def load() -> dict[str, dict[str, Any]]:
    """physics -> its score JSON."""
    return {p: json.loads((RESULTS / f"test_score_{p}.json").read_text()) for p in PHYSICS}


def methods_table(scores: dict[str, dict[str, Any]]) -> str:
    """Detection, false alarms and latency (s, samples, from the push) per method."""
    rows = []
    for p, d in scores.items():
        for m in d["methods"]:
            rows.append(
                (
                    m["method"],
                    p,
                    f"{_f(m['detection_rate'])} ({m['hits']}/{m['contact_trials']})",
                    _f(m["false_alarms_per_trial"]),
                    f"{_f(m['latency_median_s'])} / {_f(m['latency_p95_s'])}",
                    f"{_f(m['latency_median_samples'], 1)} / {_f(m['latency_p95_samples'], 1)}",
                    f"{_f(m['latency_from_push_median_s'])} / {_f(m['latency_from_push_p95_s'])}",
                )
            )
    header = (
        "method",
        "physics",
        "detection",
        "false alarms / trial",
        "latency median / p95 (s)",
        "(samples)",
        "from the push onset (s)",
    )
    return md_table(header, rows)


def _trials(scores: dict[str, dict[str, Any]], physics: str | None) -> list[dict[str, Any]]:
    out = []
    for p, d in scores.items():
        if physics is None or p == physics:
            out += d["estimation"]["trials"]
    return out


def _median(values: list[Any]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def force_table(scores: dict[str, dict[str, Any]]) -> str:
    """Window scores per estimator and physics (and both together)."""
    rows = []
    for name in ESTIMATORS:
        for p in (*PHYSICS, None):
            trials = [t for t in _trials(scores, p) if name in t["estimators"]]
            q = [t["estimators"][name] for t in trials]
            rows.append(
                (
                    name,
                    p or "both",
                    str(len(q)),
                    _f(_median([x["corr_smoothed"] for x in q])),
                    _f(_median([x["mean_force_rel_error"] for x in q])),
                )
            )
    header = (
        "estimator",
        "physics",
        "trials",
        "corr_smoothed (median)",
        "mean_force_rel_error (median)",
    )
    return md_table(header, rows)


def height_table(scores: dict[str, dict[str, Any]]) -> str:
    """The force observer per ridge height, both physics."""
    trials = _trials(scores, None)
    rows = []
    for h in sorted({t["height_mm"] for t in trials}):
        sub = [t for t in trials if t["height_mm"] == h]
        q = [t["estimators"]["force_observer"] for t in sub if "force_observer" in t["estimators"]]
        rows.append(
            (
                f"{h:g}",
                str(len(q)),
                _f(_median([t["mean_force_true_n"] for t in sub])),
                _f(_median([x["corr_smoothed"] for x in q])),
                _f(_median([x["mean_force_rel_error"] for x in q])),
            )
        )
    header = (
        "height (mm)",
        "trials",
        "true mean push, first 2 s (N)",
        "corr_smoothed",
        "rel. error",
    )
    return md_table(header, rows)


def main() -> int:
    scores = load()
    print(methods_table(scores))
    print()
    print(force_table(scores))
    print()
    print(height_table(scores))
    print()
    for p, d in scores.items():
        print(f"push_onset_median_s {p}: {_f(d['push_onset_median_s'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
