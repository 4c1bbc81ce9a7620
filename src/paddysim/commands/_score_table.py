"""``paddysim score``'s printed tables: one row per method (rates with counts and 95 %
intervals, times, margins over the clock), the per-height table, and why cells are
empty (said once)."""

from __future__ import annotations

import argparse
from typing import Any


def _fmt(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _signed(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:+.{digits}f}"


def _ci(ci: Any) -> str:
    """A 95 % interval as ``[0.34,1.00]`` (``-`` without one)."""
    return "-" if ci is None else f"[{ci[0]:.2f},{ci[1]:.2f}]"


def _rate(rate: float | None, k: int, n: int, ci: Any) -> str:
    """A rate with its counts and interval: ``1.00 2/2 [0.34,1.00]``."""
    return "-" if rate is None else f"{rate:.2f} {k}/{n} {_ci(ci)}"


#: The columns of the score tables (header, width).
_COLUMNS = (
    ("det.rate k/n [95% CI]", 24),
    ("FA-trials k/n [95% CI]", 24),
    ("FA/trial", 8),
    ("FA/min", 6),
    ("|err|med", 8),
    ("|err|p95", 8),
    ("lat.med", 7),
    ("lat.p95", 7),
    ("lat.max", 7),
)


def _cells(s: Any) -> list[str]:
    fa = s.false_alarm_trial_fraction
    return [
        _rate(s.detection_rate, s.hits, s.contact_trials, s.detection_rate_ci),
        _rate(fa, s.false_alarm_trials, s.n_trials, s.false_alarm_trial_fraction_ci),
        _fmt(s.false_alarms_per_trial),
        _fmt(s.false_alarms_per_min),
        _fmt(s.abs_error_median_s),
        _fmt(s.abs_error_p95_s),
        _fmt(s.latency_median_s),
        _fmt(s.latency_p95_s),
        _fmt(s.latency_max_s),
    ]


def _row(cells: list[str]) -> str:
    return " ".join(f"{c:>{w}}" for c, (_, w) in zip(cells, _COLUMNS, strict=True))


def empty_cell_reasons(s: Any) -> list[str]:
    """Why cells of ``s``'s row are ``-``: one phrase per reason (empty: none is)."""
    out = []
    if s.contact_trials == 0:
        out.append("det.rate, |err|, lat.: no trial with contact")
    elif s.hits == 0:
        out.append(f"|err|, lat.: no hit among {s.contact_trials} trials with contact")
    elif s.no_latency_reason is not None:
        out.append(f"lat.: {s.no_latency_reason}")
    if s.false_alarms_per_min is None and s.n_trials:
        out.append("FA/min: motor-on time unknown or zero")
    return out


def print_table(args: argparse.Namespace, report: Any, params: Any, profile: Any) -> None:
    """Print the score table of ``report``, the per-height table and the notes."""
    from paddysim.evaluation.force_quality import summarise

    first = report.methods[0]
    print(
        f"scored {first.n_trials} of {report.n_files} trials ({first.contact_trials} with "
        "contact), hit window "
        f"[-{params.early_tolerance_s:g}, +{params.late_tolerance_s:g}] s around contact"
    )
    print(
        "rates: k of n trials with their 95 % Wilson interval; det.rate over trials with "
        "contact, FA-trials over all trials; times in s"
    )
    print(
        "vs clock: detection rate and FA/trial minus those of the clock (one alarm "
        f"{profile.clock.delay_s:g} s after motor start, sensing nothing) on the same trials"
    )
    head = _row([h for h, _ in _COLUMNS])
    print(f"{'method':>16} {'mode':>7} {head} {'det-clk':>7} {'FA-clk':>7}")
    for s in report.methods:
        print(
            f"{s.method:>16} {s.mode:>7} {_row(_cells(s))} "
            f"{_signed(s.detection_rate_over_clock):>7} "
            f"{_signed(s.false_alarms_per_trial_over_clock):>7}"
        )
    _print_reasons(report.methods)
    _print_heights(report.methods)
    for s in report.methods:
        if s.risk_trials:
            print(
                f"{s.method}: stranding risk on {s.risk_trials} hits: ROC AUC "
                f"{_fmt(s.risk_auc)}, Brier {_fmt(s.risk_brier, 3)}, lead before the "
                f"stranding rule fires: median {_fmt(s.risk_lead_median_s)} s, "
                f"min {_fmt(s.risk_lead_min_s)} s"
            )
        if s.stranded_now_trials:
            detected = _rate(
                s.stranded_now_detection_rate,
                s.stranded_now_hits,
                s.stranded_now_stranded_trials,
                s.stranded_now_detection_rate_ci,
            )
            false = _rate(
                s.stranded_now_false_alarms_per_crossing,
                s.stranded_now_false_alarm_trials,
                s.stranded_now_crossing_trials,
                s.stranded_now_false_alarms_per_crossing_ci,
            )
            print(
                f"{s.method}: stranded now on {s.stranded_now_trials} trials: stranded trials "
                f"detected within 4 s of the stranding rule {detected}, crossing trials with "
                f"a false alarm {false}"
            )
    if report.estimation:
        est = summarise(report.estimation)["all"]
        print(
            f"collision force m*beta*v vs true ridge force ({est['n_trials']} trials with "
            f"contact): median correlation {_fmt(est['corr_median'])}, median lag "
            f"{_fmt(est['lag_median_s'])} s"
        )
        if est["corr_smoothed_median"] is not None:  # recordings with wheel channels
            print(
                "force observer vs true ridge force over the contact window: median "
                f"correlation of the 1 s averages {_fmt(est['corr_smoothed_median'])}, "
                "median relative error of the mean push over the first 2 s "
                f"{_fmt(est['mean_force_rel_error_median'])}"
            )


def _print_reasons(methods: list[Any]) -> None:
    """One line per method with empty cells: why each is empty (said once)."""
    for s in methods:
        reasons = empty_cell_reasons(s)
        if reasons:
            print(f"  - in {s.method} ({s.mode}): " + "; ".join(reasons))


def _print_heights(methods: list[Any]) -> None:
    """The per-height table (the JSON's ``heights``): one row per method and height."""
    if not any(s.heights for s in methods):
        return
    print("per ridge height:")
    print(f"{'method':>16} {'h (mm)':>7} {_row([h for h, _ in _COLUMNS])}")
    for s in methods:
        for height, sub in sorted(s.heights.items()):
            print(f"{s.method:>16} {height:>7g} {_row(_cells(sub))}")
    for s in methods:
        by_reason: dict[str, list[float]] = {}
        for height, sub in sorted(s.heights.items()):
            for reason in empty_cell_reasons(sub):
                by_reason.setdefault(reason, []).append(height)
        if by_reason:
            parts = [
                f"{', '.join(f'{h:g}' for h in hs)} mm: {reason}"
                for reason, hs in by_reason.items()
            ]
            print(f"  - in {s.method} ({s.mode}): " + "; ".join(parts))
