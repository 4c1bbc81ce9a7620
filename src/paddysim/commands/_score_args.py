"""``paddysim score``'s option checks: the method list, the threshold flags as limits,
the hit window, what to run (methods, budget tables, plug-ins) and the default worker
count; each bad value is a :class:`~paddysim.errors.UsageError` naming the option."""

from __future__ import annotations

import argparse
import os
from typing import Any

from detector.pipeline import METHODS, default_method
from paddysim.errors import UsageError
from paddysim.evaluation.metrics import ScoringParams

#: Fewest trials the default --workers scores in parallel processes (a worker's start-up,
#: about a second, is several trials' scoring).
AUTO_PARALLEL_MIN_TRIALS = 8

#: ``--early`` / ``--late`` defaults, s: those of
#: :class:`paddysim.evaluation.metrics.ScoringParams`.
_DEFAULT_WINDOW = ScoringParams()
DEFAULT_EARLY_S = _DEFAULT_WINDOW.early_tolerance_s
DEFAULT_LATE_S = _DEFAULT_WINDOW.late_tolerance_s


def limit_flag(name: str) -> str:
    """The flag of budget limit ``name``: the same name, dashed (``--max-latency-p95-s``)."""
    return "--" + name.replace("_", "-")


def default_workers(trials: int) -> int:
    """The default --workers for ``trials`` trials: one per core (as ``sweep`` and
    ``replicate``), or 1 below :data:`AUTO_PARALLEL_MIN_TRIALS`."""
    return (os.cpu_count() or 1) if trials >= AUTO_PARALLEL_MIN_TRIALS else 1


def _methods(text: str) -> list[str]:
    """``--method``'s list, each method once, in the given order."""
    if text == "all":
        return list(METHODS)
    out = list(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    bad = [m for m in out if m not in METHODS]
    if bad or not out:
        raise UsageError(
            f"--method: unknown {', '.join(bad) or 'empty list'}; "
            f"choose from {', '.join(METHODS)} or all"
        )
    return out


def threshold_limits(args: argparse.Namespace) -> Any:
    """The threshold flags as :class:`paddysim.evaluation.limits.Limits` (range-checked)."""
    from paddysim.evaluation.limits import BUDGET_LIMITS, Limits, check_limit_value

    flags = [(name, limit_flag(name), getattr(args, name)) for name in BUDGET_LIMITS]
    flags += [
        ("max_latency_median_s", "--max-latency", args.max_latency),
        ("max_false_alarm_trial_fraction", "--max-false-alarm-rate", args.max_false_alarm_rate),
    ]
    if args.max_latency is not None and args.max_latency_median_s is not None:
        raise UsageError("--max-latency and --max-latency-median-s set the same limit; give one")
    values = {}
    for name, flag, value in flags:
        if value is None:
            continue
        try:
            values[name] = check_limit_value(name, value, label=flag)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    return Limits(**values)


def hit_window(args: argparse.Namespace, budget: Any) -> Any:
    from paddysim.evaluation.metrics import ScoringParams

    flags = args.early is not None or args.late is not None
    if budget is not None and budget.window is not None:
        if flags:
            raise UsageError("--early/--late and the budget's [window] both set the hit window")
        return budget.window
    early = DEFAULT_EARLY_S if args.early is None else args.early
    late = DEFAULT_LATE_S if args.late is None else args.late
    try:
        return ScoringParams(early_tolerance_s=early, late_tolerance_s=late)
    except ValueError:
        raise UsageError(f"--early and --late must be times >= 0 s, got {early}, {late}") from None


def run_specs(args: argparse.Namespace, budget: Any) -> list[Any]:
    """What to score: --method's methods, the budget's tables, then each --detector."""
    from paddysim.evaluation.plugin import PluginError, load_factory
    from paddysim.evaluation.runs import RunSpec

    default = default_method(args.mode)  # the same default as paddysim detect
    names = _methods(args.method or default) if args.method or budget is None else []
    tables = {} if budget is None else {mb.method: mb for mb in budget.methods}
    names += [n for n in tables if n not in names and ":" not in n]
    plugins = list(dict.fromkeys([*args.detector, *(n for n in tables if ":" in n)]))
    runs = []
    for name in names:
        mb = tables.get(name)
        runs.append(
            RunSpec(
                method=name,
                wavelet=(mb.wavelet if mb and mb.wavelet else args.wavelet),
                mode=(mb.mode if mb and mb.mode else args.mode),
            )
        )
    for spec in plugins:
        try:
            factory = load_factory(spec)
        except PluginError as exc:
            raise UsageError(str(exc)) from None
        runs.append(
            RunSpec(
                method=spec,
                wavelet="-",
                mode="online",
                factory=factory,
                plugin=spec,
                time_limit_s=args.plugin_time_limit,
            )
        )
    return runs


def refuse_offline_latency(runs: list[Any], flags: Any, budget: Any, profile: Any) -> None:
    """UsageError when a latency limit applies to a run that decides at the end of the
    recording (offline, not causal): it has no latency to check."""
    from paddysim.evaluation.runs import decides_at_end

    tables = {} if budget is None else {mb.method: mb for mb in budget.methods}
    for run in runs:
        if not decides_at_end(run, profile):
            continue
        named = [n for n, _ in flags.items() if n.startswith("max_latency")]
        mb = tables.get(run.method)
        if mb is not None:
            limits = [mb.limits, *mb.heights.values()]
            named += [n for lim in limits for n, _ in lim.items() if n.startswith("max_latency")]
        if named:
            raise UsageError(
                f"{run.method} runs offline: it decides once the recording has ended, so it "
                f"has no latency; drop {', '.join(dict.fromkeys(named))} for it or score it "
                'online (--mode online, or mode = "online" in its budget table)'
            )
