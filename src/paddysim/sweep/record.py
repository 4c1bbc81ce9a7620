"""The sweep record (``DIR/sweep.json``): what a sweep's trials depend on besides the
code, and the check that a resumed sweep is the same one (else :class:`SweepMismatch`,
naming what differs).  The trial and config functions are recorded by name
(``module:qualname``) and resolved from it (:func:`resolve_callable`)."""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from paddysim.engine import installed_version
from paddysim.errors import UsageError
from paddysim.physics.params import (
    MOTOR_OFF_S,
    MOTOR_ON_S,
    TRIAL_DURATION_S,
)
from paddysim.sweep.plan import SweepSpec, TrialPlan
from paddysim.trial.stamp import physics_fingerprint

#: Version of the ``sweep.json`` layout.
SWEEP_FORMAT = "paddysim-sweep/1"


class SweepMismatch(UsageError):
    """The output directory holds a sweep made with different parameters."""


#: The module of the default trial and config functions (their names are recorded).
DEFAULTS_MODULE = "paddysim.sweep.run"

#: The default functions' names in sweep records made before paddysim's modules moved into
#: layer packages (the flat ``paddysim.sweep`` module): such a sweep resumes as the same one.
FORMER_CALLABLE_NAMES = {
    f"paddysim.sweep:{name}": f"{DEFAULTS_MODULE}:{name}"
    for name in ("simulate_trial", "runner_config", "plan_as_config")
}


def callable_name(fn: Callable[..., Any]) -> str:
    """``module:qualname`` of a module-level function (recorded in sweep.json)."""
    return f"{fn.__module__}:{fn.__qualname__}"


def current_callable_name(name: str) -> str:
    """``name`` as recorded in sweep.json, with a former module path of a default function
    replaced by its current one."""
    return FORMER_CALLABLE_NAMES.get(name, name)


def resolve_callable(name: str) -> Callable[..., Any]:
    """Import ``module:function``; UsageError when it does not exist."""
    module_name, sep, attr = current_callable_name(name).partition(":")
    if not sep or not module_name or not attr:
        raise UsageError(f"expected MODULE:FUNCTION, got {name!r}")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"cannot import {name}: {exc}") from None
    if not callable(obj):
        raise UsageError(f"{name} is not callable")
    return obj


def make_record(spec: SweepSpec, plans: list[TrialPlan], trial_fn: Any, config_fn: Any) -> dict:
    """The sweep record of ``spec``'s ``plans`` run with ``trial_fn`` and ``config_fn``
    (``sweep.json`` without the version and provenance; times in s, heights in mm)."""
    # "perturb" and "run_up_m" only when set, so the records of nominal sweeps in the
    # paper's layout made before they existed match
    extra: dict[str, Any] = {"perturb": True} if spec.perturb else {}
    if spec.run_up_m is not None:
        extra["run_up_m"] = list(spec.run_up_m)
    return {
        **extra,
        "format": SWEEP_FORMAT,
        "preset": spec.preset,
        "seed": spec.seed,
        "orientation": spec.orientation,
        "duration_s": spec.duration_s,
        # the full schedule's motor-on, motor-off and end times, s: sweeps made before the
        # drive time became 18 s (2-14-18 s) have none and are not resumed with 2-20-24 s
        "schedule_s": [MOTOR_ON_S, MOTOR_OFF_S, TRIAL_DURATION_S],
        "trial_fn": callable_name(trial_fn),
        "config_fn": callable_name(config_fn),
        "trials": [
            {"id": p.trial_id, "height_mm": p.height_mm, "seed": p.seed, "file": p.file}
            for p in plans
        ],
    }


def check_same_sweep(path: Path, record: dict) -> None:
    """Raise :class:`SweepMismatch` unless the sweep record at ``path`` is ``record``
    (recorded on the same physics; former names of the default functions allowed)."""
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SweepMismatch(f"cannot read {path}: {exc}") from None
    if not isinstance(old, dict):
        raise SweepMismatch(f"{path} is not a sweep record")
    old.pop("paddysim_version", None)
    _check_same_physics(path, old.pop("provenance", None))
    for key in ("trial_fn", "config_fn"):
        if isinstance(old.get(key), str):
            old[key] = current_callable_name(old[key])
    differing = sorted(k for k in set(record) | set(old) if record.get(k) != old.get(k))
    if differing:
        raise SweepMismatch(
            f"{path.parent} holds a sweep made with different parameters "
            f"({', '.join(differing)} differ: {_differences(record, old)}); "
            "use a new output directory"
        )


def _check_same_physics(path: Path, recorded: object) -> None:
    """Refuse to resume a sweep simulated on other physics (another MuJoCo release, or
    changed model code): one directory holds trials of one physics fingerprint."""
    if not isinstance(recorded, dict) or "physics_fingerprint" not in recorded:
        return  # a sweep.json written before provenance was recorded
    now = physics_fingerprint()
    if recorded["physics_fingerprint"] != now:
        engine = recorded.get("engine", {}) if isinstance(recorded.get("engine"), dict) else {}
        raise SweepMismatch(
            f"{path.parent} was simulated on other physics (fingerprint "
            f"{recorded['physics_fingerprint']}, MuJoCo {engine.get('mujoco', '?')}) than "
            f"this install's ({now}, MuJoCo {installed_version('mujoco')}); "
            "use a new output directory"
        )


def _per_height(record: dict) -> dict[float, int]:
    """Trials per height (mm) of a sweep record's trial list."""
    counts: dict[float, int] = {}
    trials = record.get("trials")
    for t in trials if isinstance(trials, list) else []:
        if isinstance(t, dict) and isinstance(t.get("height_mm"), (int, float)):
            counts[float(t["height_mm"])] = counts.get(float(t["height_mm"]), 0) + 1
    return counts


def _differences(new: dict, old: dict) -> str:
    """What differs between two sweep records, as 'KEY NEW here, OLD there' phrases
    (the trial list as heights and trials per height)."""
    parts = []
    new_h, old_h = _per_height(new), _per_height(old)
    if list(new_h) != list(old_h):
        parts.append(f"heights {_mm(new_h)} mm asked, {_mm(old_h)} mm there")
    elif new_h != old_h:
        parts.append(f"trials per height {_counts(new_h)} asked, {_counts(old_h)} there")
    for key in sorted(set(new) | set(old)):
        if key != "trials" and new.get(key) != old.get(key):
            parts.append(f"{key} {new.get(key)!r} asked, {old.get(key)!r} there")
    if not parts:  # the same heights and counts: the trials' seeds or files differ
        parts.append("the trial seeds or files differ")
    return "; ".join(parts)


def _mm(per_height: dict[float, int]) -> str:
    return ",".join(f"{h:g}" for h in per_height) or "none"


def _counts(per_height: dict[float, int]) -> str:
    return ",".join(f"{h:g}:{n}" for h, n in per_height.items())
