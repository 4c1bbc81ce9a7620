"""Detection budget files (``paddysim score --budget FILE.toml``): read and validate.

Layout (every table and key optional except at least one method table)::

    [window]                  # the hit window around the true contact, s
    early_s = 0.25
    late_s = 1.0

    [paper]                   # a registered method, or "MODULE:FACTORY" (a plug-in)
    mode = "offline"          # "offline" | "online" (default: the command line's)
    wavelet = "paul"          # "paul" | "morlet" | "mexhat" (default: the command line's)
    min_detection_rate = 0.5
    max_false_alarms_per_trial = 0.5
    max_false_alarms_per_min = 2.0
    max_abs_error_median_s = 0.5
    max_abs_error_p95_s = 1.0
    max_latency_median_s = 6.0
    max_latency_p95_s = 8.0
    max_latency_max_s = 10.0

    [paper.heights.50]        # the same limits, on the trials at one ridge height (mm)
    min_detection_rate = 0.4

    [tolerance]               # score --baseline: how much worse than the baseline run a
    detection_rate = 0.05     # budgeted metric may get (its unit; metrics not named: 0)
    latency_median_s = 0.1

Any unknown key, wrong type or impossible value (a rate outside [0, 1], a negative time
or count), and a method or height table without a limit (it would always pass), raises
:class:`BudgetError` with one line naming the key.  The pass/fail rule
itself is :func:`paddysim.evaluation.limits.check_budget`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from paddysim.evaluation.limits import (
    BUDGET_LIMITS,
    LIMIT_METRICS,
    Budget,
    Limits,
    MethodBudget,
    check_limit_value,
)
from paddysim.evaluation.metrics import ScoringParams
from paddysim.physics.params import MAX_RIDGE_HEIGHT_M

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 needs the tomli backport
    import tomli as tomllib  # type: ignore[no-redef]

WINDOW_KEYS = {"early_s": "early_tolerance_s", "late_s": "late_tolerance_s"}
METHOD_KEYS = ("mode", "wavelet", "heights", *BUDGET_LIMITS)
#: Ridge heights a per-height table may name, mm (the sweep's range).
MIN_HEIGHT_MM, MAX_HEIGHT_MM = 0.0, MAX_RIDGE_HEIGHT_M * 1e3


_KNOWN_LIMITS = ", ".join(BUDGET_LIMITS)
#: The CI budget sweep's trials per ridge height, mm (tests/test_ci_budget.py).
CI_TRIALS_PER_HEIGHT: dict[float, int] = {0.0: 4, 40.0: 4, 50.0: 4, 60.0: 4}


def ci_sweep_spec() -> Any:
    """The CI budget sweep (a :class:`paddysim.sweep.plan.SweepSpec`): 16 trials, sweep seed
    the first of the registry's ``ci_budget`` range, the full schedule and run-ups drawn
    in :data:`paddysim.physics.params.RUN_UP_RANGE_M` (so that the contact time is no clue).  The
    budget's limits are derived for it (experiments/derive_budget.py)."""
    from paddysim.physics.params import RUN_UP_RANGE_M
    from paddysim.seeds import seed_range
    from paddysim.sweep.plan import SweepSpec

    return SweepSpec(
        trials_per_height=dict(CI_TRIALS_PER_HEIGHT),
        seed=seed_range("ci_budget").first,
        duration_s=None,
        run_up_m=RUN_UP_RANGE_M,
    )


class BudgetError(ValueError):
    """A budget file that cannot be used (one line naming the file and the key)."""


def _limits(table: dict[str, Any], where: str, allowed: tuple[str, ...]) -> Limits:
    values: dict[str, float] = {}
    for key, value in table.items():
        if key not in allowed:
            raise BudgetError(f"{where}: unknown key {key!r} (known: {', '.join(allowed)})")
        if key in BUDGET_LIMITS:
            try:
                values[key] = check_limit_value(key, value)
            except ValueError as exc:
                raise BudgetError(f"{where}.{key}: {exc}") from None
    return Limits(**values)


def _height(key: str, where: str) -> float:
    try:
        h = float(key)
    except ValueError:
        raise BudgetError(f"{where}: {key!r} is not a ridge height in mm") from None
    if not (math.isfinite(h) and MIN_HEIGHT_MM <= h <= MAX_HEIGHT_MM):
        raise BudgetError(
            f"{where}: height {key!r} mm is outside {MIN_HEIGHT_MM:g}..{MAX_HEIGHT_MM:g} mm"
        )
    return h


def _choice(table: dict[str, Any], key: str, choices: tuple[str, ...], where: str) -> str | None:
    value = table.get(key)
    if value is None:
        return None
    if not isinstance(value, str) or value not in choices:
        raise BudgetError(f"{where}.{key}: {value!r} is not one of {', '.join(choices)}")
    return value


def _method(
    name: str, table: Any, where: str, modes: tuple[str, ...], wavelets: tuple[str, ...]
) -> MethodBudget:
    if not isinstance(table, dict):
        raise BudgetError(f"{where}: {name!r} must be a table [{name}], got a value")
    limits = _limits(table, where, METHOD_KEYS)
    mode = _choice(table, "mode", modes, where)
    wavelet = _choice(table, "wavelet", wavelets, where)
    heights_table = table.get("heights", {})
    if not isinstance(heights_table, dict):
        raise BudgetError(f"{where}.heights must be a table of heights, e.g. [{name}.heights.50]")
    heights: dict[float, Limits] = {}
    for key, sub in heights_table.items():
        hwhere = f"{where}.heights.{key}"
        if not isinstance(sub, dict):
            raise BudgetError(f"{hwhere} must be a table of limits")
        height_limits = _limits(sub, hwhere, BUDGET_LIMITS)
        if not height_limits.items():
            raise BudgetError(f"{hwhere}: no limits (give at least one of {_KNOWN_LIMITS})")
        height = _height(key, hwhere)
        if height in heights:  # "50" and "50.0": one height, two tables
            first = next(k for k in heights_table if _height(k, hwhere) == height)
            raise BudgetError(
                f"{hwhere}: the same height as {name}.heights.{first} ({height:g} mm); "
                "give each height one table"
            )
        heights[height] = height_limits
    if not limits.items() and not heights:
        raise BudgetError(
            f"{where}: no limits, so it would always pass (give at least one of {_KNOWN_LIMITS})"
        )
    return MethodBudget(method=name, mode=mode, wavelet=wavelet, limits=limits, heights=heights)


def parse_budget(
    data: dict[str, Any],
    *,
    source: str,
    methods: tuple[str, ...],
    modes: tuple[str, ...],
    wavelets: tuple[str, ...],
) -> Budget:
    """A :class:`paddysim.evaluation.limits.Budget` from parsed TOML ``data``.

    ``methods``: the registered method names; a table named ``MODULE:FACTORY`` (quoted in
    TOML) is a plug-in detector.  ``source`` names the file in errors.
    """
    window = None
    tolerances: dict[str, float] = {}
    tables: list[MethodBudget] = []
    for key, value in data.items():
        where = f"{source}: [{key}]"
        if key == "window":
            if not isinstance(value, dict):
                raise BudgetError(f"{where} must be a table")
            window = _window(value, where)
        elif key == "tolerance":
            if not isinstance(value, dict):
                raise BudgetError(f"{where} must be a table")
            tolerances = _tolerances(value, where)
        elif key in methods or ":" in key:
            tables.append(_method(key, value, f"{source}: {key}", modes, wavelets))
        else:
            raise BudgetError(
                f"{source}: unknown table or key {key!r} (methods: {', '.join(methods)}, "
                "MODULE:FACTORY, window or tolerance)"
            )
    if not tables:
        raise BudgetError(f"{source}: no method table (e.g. [paper])")
    return Budget(window=window, methods=tuple(tables), tolerances=tolerances)


#: Metrics a [tolerance] table may name: those the limits bound.
TOLERANCE_METRICS = tuple(dict.fromkeys(LIMIT_METRICS[k][0] for k in BUDGET_LIMITS))


def _tolerances(table: dict[str, Any], where: str) -> dict[str, float]:
    out = {}
    for key, value in table.items():
        if key not in TOLERANCE_METRICS:
            raise BudgetError(
                f"{where}: unknown metric {key!r} (known: {', '.join(TOLERANCE_METRICS)})"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BudgetError(f"{where}.{key} must be a number, got {value!r}")
        if not (math.isfinite(value) and value >= 0.0):
            raise BudgetError(f"{where}.{key} must be a finite number >= 0, got {value!r}")
        out[key] = float(value)
    return out


def _window(table: dict[str, Any], where: str) -> ScoringParams:
    kwargs = {}
    for key, value in table.items():
        if key not in WINDOW_KEYS:
            raise BudgetError(f"{where}: unknown key {key!r} (known: {', '.join(WINDOW_KEYS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BudgetError(f"{where}.{key} must be a number of s, got {value!r}")
        if not (math.isfinite(value) and value >= 0.0):
            raise BudgetError(f"{where}.{key} must be a time >= 0 s, got {value!r}")
        kwargs[WINDOW_KEYS[key]] = float(value)
    return ScoringParams(**kwargs)


def load_budget(
    path: str | os.PathLike[str],
    *,
    methods: tuple[str, ...],
    modes: tuple[str, ...],
    wavelets: tuple[str, ...],
) -> Budget:
    """Read and validate a budget TOML file (:class:`BudgetError` on any problem)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise BudgetError(f"--budget {p}: cannot read it: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise BudgetError(f"--budget {p}: not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BudgetError(f"--budget {p}: not valid TOML: {exc}") from None
    return parse_budget(data, source=p.name, methods=methods, modes=modes, wavelets=wavelets)
