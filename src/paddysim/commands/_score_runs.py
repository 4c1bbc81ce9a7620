"""What ``paddysim score`` runs: ``--method``'s methods, the budget's method tables, then
each ``--detector`` plug-in (as :class:`paddysim.evaluation.runs.RunSpec`), and the
refusal of a latency limit on a run that decides only at the end of the recording."""

from __future__ import annotations

import argparse
from typing import Any

from detector.pipeline import METHODS, WHEEL_METHODS, default_method
from paddysim.errors import UsageError


def _methods(text: str, has_wheels: bool) -> list[str]:
    """``--method``'s list, each method once, in the given order ("all": every method,
    those that need wheel channels only for recordings with them)."""
    if text == "all":
        return [m for m in METHODS if has_wheels or m not in WHEEL_METHODS]
    out = list(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    bad = [m for m in out if m not in METHODS]
    if bad or not out:
        raise UsageError(
            f"--method: unknown {', '.join(bad) or 'empty list'}; "
            f"choose from {', '.join(METHODS)} or all"
        )
    return out


def run_specs(
    args: argparse.Namespace, budget: Any, *, has_wheels: bool = False, profile: Any = None
) -> list[Any]:
    """What to score: --method's methods, the budget's tables, then each --detector.
    Without ``--method`` and a budget: the default of ``paddysim detect`` in ``--mode``
    for recordings with (``has_wheels``) or without wheel channels under ``profile``."""
    from paddysim.evaluation.plugin import PluginError, load_factory
    from paddysim.evaluation.runs import RunSpec

    # the same default as paddysim detect
    default = default_method(args.mode, has_wheels=has_wheels, profile=profile)
    names = _methods(args.method or default, has_wheels) if args.method or budget is None else []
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
