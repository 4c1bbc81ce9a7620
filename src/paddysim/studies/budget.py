"""Derive the detection budget (``experiments/budget.toml``) from held-out scores by the
documented margin rule (the rule is in ``experiments/derive_budget.py``'s docstring).

The limits come from a held-out sweep (sweep seeds ``budget_held_out`` of the seed
registry), never from the CI sweep they are applied to (``ci_budget``): a rate floor by
the binomial, false-alarm ceilings by the Poisson, timing limits as the held-out value
plus a margin, each method's table as TOML lines (:func:`method_table`) and the whole file
(:func:`budget_toml`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from scipy.stats import binom, poisson

from detector.pipeline import default_method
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


def header(heldout: str, scores: Sequence[dict[str, Any]]) -> str:
    """The budget file's header comment: where it comes from, where it is applied, and the
    held-out scores (``heldout``: how the held-out sweep was made)."""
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
