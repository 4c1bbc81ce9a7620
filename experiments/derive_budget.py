"""Derive experiments/budget.toml from held-out scores by the documented margin rule.

The limits of the project's detection budget come from a held-out sweep (sweep seeds
``budget_held_out`` of the seed registry), never from the CI sweep they are applied to
(``ci_budget``).  Score the held-out sweep once per mode, then derive:

    paddysim sweep --out heldout --heights 0,40,50,60 --trials 8 --seed 30201 --workers 2
    paddysim score heldout --method paper,paper-gyro,clock --json > offline.json
    paddysim score heldout --method logistic,cusum,clock --mode online --json > online.json
    python experiments/derive_budget.py offline.json online.json --out experiments/budget.toml

Margin rule, the same for every method (n contact trials and N trials of the CI sweep,
M its minutes of motor-on time, computed from its plan without simulating it):

* ``min_detection_rate``: the largest k/n with P(X < k) <= 5 % for X ~ Binomial(n, p), p
  the held-out rate (a held-out n/n or 0/n is taken as 1 - 3/n or 3/n, the rule of three);
* ``max_false_alarms_per_trial`` / ``_per_min``: the smallest count m with P(X > m) <= 5 %
  for X ~ Poisson(N f), f the held-out false alarms per trial (3 / held-out trials when
  none was seen), as m / N and m / M;
* timing limits: the held-out value + 0.25 s (a third of a lobe period), rounded up to
  0.05 s; a metric without held-out data gets no limit.  Offline decisions are made at the
  trace's end, so offline latency is not budgeted.

The clock (``clock``) gets no table: it is the negative control, which the CI test runs
against the budget of the default online method and requires to fail.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from scipy.stats import binom, poisson

from detector.fileio import atomic_path
from detector.pipeline import default_method
from paddysim.evaluation.budget import ci_sweep_spec
from paddysim.physics.runup import resolve_run_up
from paddysim.physics.trial_config import TrialConfig
from paddysim.seeds import seed_range
from paddysim.sweep.plan import SweepSpec
from paddysim.sweep.run import runner_config

#: One-sided error of every limit.
ALPHA = 0.05
#: Added to every held-out timing value, s (a third of the 0.75 s lobe period).
TIMING_MARGIN_S = 0.25
#: Timing limits are rounded up to this, s.
TIMING_STEP_S = 0.05
#: Timing metrics budgeted (online: all; offline: the error only).
ONLINE_TIMING = (
    "abs_error_median_s",
    "abs_error_p95_s",
    "latency_median_s",
    "latency_p95_s",
    "latency_max_s",
)
OFFLINE_TIMING = ("abs_error_median_s", "abs_error_p95_s")
#: Methods given no table: the clock is the negative control.
NEGATIVE_CONTROLS = ("clock",)


def ci_composition(spec: SweepSpec) -> tuple[int, int, float]:
    """(trials, trials with a ridge, motor-on minutes) of the CI sweep ``spec``, from its plan:
    each trial's run-up is drawn as the simulator draws it, and with it its schedule."""
    n, contact, minutes = 0, 0, 0.0
    for plan in spec.plans():
        config: TrialConfig = resolve_run_up(runner_config(plan), plan.seed)
        n += 1
        contact += plan.height_m > 0.0
        minutes += (config.motor_off_s - config.motor_on_s) / 60.0
    return n, contact, minutes


def rate_floor(p_heldout: float, n_heldout: int, n_ci: int) -> tuple[float, int]:
    """(limit, k): the largest k / n_ci with P(X < k) <= ALPHA, X ~ Binomial(n_ci, p)."""
    p = min(max(p_heldout, 3.0 / n_heldout), 1.0 - 3.0 / n_heldout)
    k = 0
    while k < n_ci and binom.cdf(k, n_ci, p) <= ALPHA:  # P(X < k + 1) = cdf(k)
        k += 1
    return math.floor(k / n_ci * 100) / 100, k


def alarm_ceiling(f_heldout: float, n_heldout: int, n_ci: int) -> int:
    """The smallest count m with P(X > m) <= ALPHA, X ~ Poisson(n_ci f)."""
    f = f_heldout if f_heldout > 0 else 3.0 / n_heldout
    m = 0
    while poisson.sf(m, n_ci * f) > ALPHA:
        m += 1
    return m


def timing_limit(value: float) -> float:
    """Held-out ``value`` (s) + the margin, rounded up to TIMING_STEP_S."""
    steps = math.ceil(round((value + TIMING_MARGIN_S) / TIMING_STEP_S, 6))
    return round(steps * TIMING_STEP_S, 2)


def method_table(score: dict[str, Any], n: int, n_contact: int, minutes: float) -> list[str]:
    """The TOML lines of one method's table, each with its held-out value as a comment."""
    lines = [f'mode = "{score["mode"]}"']
    if score["mode"] == "offline":
        lines.append(f'wavelet = "{score["wavelet"]}"')
    rate, n_trials = score["detection_rate"], score["n_trials"]
    hits = round(rate * score["contact_trials"]) if rate is not None else 0
    k = 0
    if rate is not None:
        limit, k = rate_floor(rate, score["contact_trials"], n_contact)
        lines.append(
            f"min_detection_rate = {limit:.2f}  # held-out {rate:.3f} "
            f"({hits}/{score['contact_trials']}) -> {k}/{n_contact}"
        )
    fa = score["false_alarms_per_trial"] or 0.0
    m = alarm_ceiling(fa, n_trials, n)
    lines.append(
        f"max_false_alarms_per_trial = {math.ceil(m / n * 100) / 100:.2f}  # held-out "
        f"{fa:.3f} ({score['false_alarms']}/{n_trials}) -> {m}/{n}"
    )
    lines.append(
        f"max_false_alarms_per_min = {math.ceil(m / minutes * 100) / 100:.2f}  # -> {m} / "
        f"{minutes:.2f} min"
    )
    timing = ONLINE_TIMING if score["mode"] == "online" else OFFLINE_TIMING
    if k == 0:  # the CI sweep may hold no hit at all: a timing limit would be undefined
        lines.append("# no timing limits: the detection floor is 0 hits on the CI sweep")
        timing = ()
    for name in timing:
        value = score.get(name)
        if value is not None:
            lines.append(
                f"max_{name} = {timing_limit(value):.2f}  # held-out {value:.3f} + "
                f"{TIMING_MARGIN_S:g}, rounded up"
            )
    return lines


def budget_toml(
    scores: Sequence[dict[str, Any]], ci: SweepSpec, header: str, window: dict[str, float]
) -> str:
    """The whole budget file: the header comment, the window, one table per method."""
    n, n_contact, minutes = ci_composition(ci)
    out = [header.rstrip(), ""]
    out += ["[window]  # the hit window, s", f"early_s = {float(window['early_s'])!r}"]
    out += [f"late_s = {float(window['late_s'])!r}", ""]
    for s in scores:
        if s["method"] in NEGATIVE_CONTROLS:
            continue
        out.append(f"[{s['method']}]")
        out += method_table(s, n, n_contact, minutes)
        out.append("")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scores", nargs="+", type=Path, help="paddysim score --json outputs")
    ap.add_argument("--out", type=Path, required=True, help="budget TOML to write")
    ap.add_argument("--heldout", default="", help="how the held-out sweep was made (header)")
    args = ap.parse_args(argv)
    scores: list[dict[str, Any]] = []
    window: dict[str, float] = {}
    for path in args.scores:
        record = json.loads(path.read_text(encoding="utf-8"))
        scores += record["methods"]
        window = record["window"]
    header = _header(args.heldout, scores)
    text = budget_toml(scores, ci_sweep_spec(), header, window)
    with atomic_path(args.out) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    print(text)


def _header(heldout: str, scores: Sequence[dict[str, Any]]) -> str:
    ci = seed_range("ci_budget")
    lines = [
        "# The project's detection budget (paddysim score --budget experiments/budget.toml).",
        "# Generated by experiments/derive_budget.py (the margin rule is in its docstring)",
        f"# from held-out scores ({heldout});",
        f"# applied by tests/test_ci_budget.py to the CI sweep (sweep seeds {ci.first}-{ci.last}),",
        "# whose negative control, the clock, must fail the "
        f"[{default_method('online')}] table.  Held-out scores, for the record:",
    ]
    for s in scores:
        lines.append(
            f"#   {s['method']:>10} {s['mode']:>7}: detection {_r(s['detection_rate'])}, "
            f"FA/trial {_r(s['false_alarms_per_trial'])}, latency median "
            f"{_r(s['latency_median_s'])} s"
        )
    return "\n".join(lines)


def _r(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


if __name__ == "__main__":
    main()
