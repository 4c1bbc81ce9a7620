"""Named parameter sets of the detector (model, decision rule, baselines) with their provenance.

The paper's Table 2 (the estimator's parameters) was lost, so every parameter set is
identified or tuned on data and carries a record of how:

* ``"synthetic"``: the code defaults, tuned on ``src/detector/estimation/synthetic.py`` traces (the
  filter's own model): docs/detector.md.
* ``"paddysim"``: identified and tuned on simulated trials (``experiments/tune_detector.py``:
  the drive and pitch model identified on no-obstacle trials, the rule's thresholds tuned on
  training seeds and scored on held-out seeds).  The default of ``paddysim detect`` and
  ``paddysim score``.

Two filter configurations of the paper's rule live in a profile: the section
``paper_filter`` (method ``paper``: the paper's two-accelerometer filter, its model, its
rule per wavelet and how they were chosen, :mod:`detector.decision.paper_filter`) and the top-level
``model`` / ``use_gyro`` / ``decision`` (method ``paper-gyro``: the gyro-aided,
likelihood-identified filter, whose model the EKF baselines share).

A profile is a JSON file (``profiles/<name>.json`` in this package, or any path); the
fields not in the file keep their code defaults (a file without ``paper_filter``, written
before it existed, gets :func:`detector.decision.paper_filter.legacy_paper_filter`: the simulator's
two-accelerometer model with the rule's wavelet defaults).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from detector.assessment.risk import RiskModel
from detector.assessment.stranded import StrandedParams
from detector.decision import DecisionParams
from detector.decision.baselines import (
    AccelThresholdParams,
    BetaThresholdParams,
    ClockParams,
    CusumParams,
)
from detector.decision.features import FeatureParams
from detector.decision.logistic import LogisticParams
from detector.decision.paper_filter import PaperFilter, legacy_paper_filter
from detector.decision.wheel_dob import WheelDobParams
from detector.decision.wheel_features import WheelFeatureParams
from detector.estimation.force_observer import ForceObserverParams
from detector.estimation.model import ModelParams
from detector.estimation.sensor_correction import SensorCorrection
from detector.estimation.speed_ekf import SpeedAidParams
from detector.fileio import atomic_path
from detector.profiles.validate import ProfileError, build, check_value
from detector.spectral.wavelets import WAVELET_NAMES

PROFILE_DIR = Path(__file__).resolve().parent
BUILTIN = ("synthetic", "paddysim")


@dataclass(frozen=True, kw_only=True)
class Profile:
    """Everything a detector needs besides the trace.

    Attributes:
        name: profile name.
        model: the gyro-aided estimator's robot model (method ``paper-gyro`` and the EKF
            baselines).
        decision: the paper's rule per mother wavelet ("paul", "morlet", "mexhat") on the
            gyro-aided filter (method ``paper-gyro``).
        use_gyro: add the gyro's pitch rate to that estimator's measurements.
        paper_filter: the paper's two-accelerometer filter and its rule (method ``paper``).
        accel_threshold, beta_threshold, cusum: the baselines' parameters.
        clock: the clock baseline's delay after motor start and its provenance (a profile
            without a ``clock`` section has the code default).
        features: windows of the causal features (:mod:`detector.decision.features`).
        logistic: the fast online classifier (:mod:`detector.decision.logistic`).
        risk: the stranding-risk model (:mod:`detector.assessment.risk`, docs/risk.md), or None: the
            IMU-only model (and the fallback for recordings without wheel channels).
        risk_wheels: the risk model with wheel-channel features, or None (docs/risk.md).
        stranded: the stranded-now rule (:mod:`detector.assessment.stranded`), or None.
        wheel_features: the wheel-aware detector's lobe-phase baseline and windows
            (:mod:`detector.decision.wheel_features`), or None (the code defaults).
        wheel_logistic: the wheel-aware detector's classifier and alarm logic
            (:mod:`detector.decision.wheel_logistic`), or None: recordings with wheel
            channels then keep method ``logistic`` as the online default.
        speed_aid: the speed-aided EKF's wheel-speed row (:mod:`detector.estimation.speed_ekf`), or
            None (docs/detector.md).
        wheel_dob: the wheel disturbance observer (:mod:`detector.decision.wheel_dob`), or
            None: its code defaults.
        force_observer: the force observer (:mod:`detector.estimation.force_observer`), or
            None: its code defaults.
        sensor: a fitted levelling rotation and gyro bias applied to every trace before
            detection (:mod:`detector.estimation.sensor_correction`, ``paddysim
            fit-profile``), or None.
        provenance: how the values were obtained (free-form, JSON).
    """

    name: str
    model: ModelParams = field(default_factory=ModelParams)
    decision: dict[str, DecisionParams] = field(
        default_factory=lambda: {w: DecisionParams.for_wavelet(w) for w in WAVELET_NAMES}
    )
    use_gyro: bool = False
    paper_filter: PaperFilter = field(default_factory=PaperFilter)
    accel_threshold: AccelThresholdParams = field(default_factory=AccelThresholdParams)
    beta_threshold: BetaThresholdParams = field(default_factory=BetaThresholdParams)
    cusum: CusumParams = field(default_factory=CusumParams)
    clock: ClockParams = field(default_factory=ClockParams)
    features: FeatureParams = field(default_factory=FeatureParams)
    logistic: LogisticParams = field(default_factory=LogisticParams)
    risk: RiskModel | None = None
    risk_wheels: RiskModel | None = None
    stranded: StrandedParams | None = None
    wheel_features: WheelFeatureParams | None = None
    wheel_logistic: LogisticParams | None = None
    speed_aid: SpeedAidParams | None = None
    wheel_dob: WheelDobParams | None = None
    force_observer: ForceObserverParams | None = None
    sensor: SensorCorrection | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    def risk_model(self, has_wheels: bool) -> RiskModel | None:
        """The risk model for a recording with (``has_wheels``) or without wheel channels:
        ``risk_wheels`` when it applies, else the IMU-only ``risk``."""
        if has_wheels and self.risk_wheels is not None:
            return self.risk_wheels
        return self.risk

    def decision_for(self, wavelet: str) -> DecisionParams:
        """The rule's parameters for ``wavelet`` (the wavelet defaults when not tuned)."""
        return self.decision.get(wavelet, DecisionParams.for_wavelet(wavelet))


#: The parameter sections of a profile: key -> its dataclass.
SECTIONS: dict[str, type] = {
    "model": ModelParams,
    "accel_threshold": AccelThresholdParams,
    "beta_threshold": BetaThresholdParams,
    "cusum": CusumParams,
    "clock": ClockParams,
    "features": FeatureParams,
    "logistic": LogisticParams,
}
#: Every top-level key a profile may have.
#: Optional sections (absent or null: None): key -> its dataclass.
OPTIONAL_SECTIONS: dict[str, type] = {
    "risk": RiskModel,
    "risk_wheels": RiskModel,
    "stranded": StrandedParams,
    "wheel_features": WheelFeatureParams,
    "wheel_logistic": LogisticParams,
    "speed_aid": SpeedAidParams,
    "wheel_dob": WheelDobParams,
    "force_observer": ForceObserverParams,
    "sensor": SensorCorrection,
}
PROFILE_KEYS = (
    "name",
    "decision",
    "use_gyro",
    "paper_filter",
    *OPTIONAL_SECTIONS,
    "provenance",
    *SECTIONS,
)


def profile_from_dict(data: dict[str, Any]) -> Profile:
    """A Profile from its JSON form (fields not given keep their defaults).

    Raises :class:`ProfileError` (a ValueError; one line naming the key) on an unknown
    key, a wrongly typed value or one out of its range.
    """
    if not isinstance(data, dict):
        raise ProfileError(f"profile: expected a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - set(PROFILE_KEYS))
    if unknown:
        raise ProfileError(
            f"profile: unknown key(s) {', '.join(map(repr, unknown))} "
            f"(known: {', '.join(PROFILE_KEYS)})"
        )
    base = Profile(name=check_value(str, data.get("name", "custom"), "name"))
    decision = _decisions(data.get("decision", {}), "decision", base.decision)
    sections = {
        key: build(cls, data.get(key, {}), key, base=getattr(base, key))
        for key, cls in SECTIONS.items()
    }
    optional = {
        key: None if data.get(key) is None else build(cls, data[key], key)
        for key, cls in OPTIONAL_SECTIONS.items()
    }
    if optional["risk_wheels"] is not None and not optional["risk_wheels"].uses_wheels:
        raise ProfileError("profile risk_wheels: the model uses no wheel feature")
    if optional["risk"] is not None and optional["risk"].uses_wheels:
        raise ProfileError(
            "profile risk: the IMU-only model uses a wheel feature (put it in risk_wheels)"
        )
    return replace(
        base,
        decision=decision,
        use_gyro=check_value(bool, data.get("use_gyro", base.use_gyro), "use_gyro"),
        paper_filter=paper_filter_from_dict(data["paper_filter"])
        if "paper_filter" in data
        else legacy_paper_filter(),
        **optional,
        provenance=check_value(dict, data.get("provenance", {}), "provenance"),
        **sections,
    )


def _decisions(data: Any, where: str, base: dict[str, DecisionParams]) -> dict[str, DecisionParams]:
    """The rule per wavelet of a ``decision`` object (``where``: its key, for messages);
    wavelets not given keep ``base``'s.  Raises :class:`ProfileError` naming the key."""
    if not isinstance(data, dict):
        raise ProfileError(f"profile {where}: expected an object, got {data!r}")
    out = dict(base)
    for wavelet, values in data.items():
        if wavelet not in WAVELET_NAMES:
            raise ProfileError(
                f"profile {where}: unknown wavelet {wavelet!r} (known: {', '.join(WAVELET_NAMES)})"
            )
        out[wavelet] = build(
            DecisionParams, values, f"{where}.{wavelet}", base=DecisionParams.for_wavelet(wavelet)
        )
    return out


def paper_filter_from_dict(data: Any) -> PaperFilter:
    """The ``paper_filter`` section; fields not given keep the values of
    :func:`detector.decision.paper_filter.legacy_paper_filter` (the simulator's model).  Raises
    :class:`ProfileError` naming the key, like the other sections."""
    if not isinstance(data, dict):
        raise ProfileError(f"profile paper_filter: expected an object, got {data!r}")
    unknown = sorted(set(data) - {"model", "decision", "provenance"})
    if unknown:
        raise ProfileError(f"profile paper_filter: unknown field(s) {', '.join(unknown)}")
    base = legacy_paper_filter()
    decision = _decisions(data.get("decision", {}), "paper_filter.decision", base.decision)
    return PaperFilter(
        model=build(ModelParams, data.get("model", {}), "paper_filter.model", base=base.model),
        decision=decision,
        provenance=check_value(dict, data.get("provenance", {}), "paper_filter.provenance"),
    )


def paper_filter_to_dict(paper_filter: PaperFilter) -> dict[str, Any]:
    """The JSON form of the ``paper_filter`` section."""
    return {
        "model": asdict(paper_filter.model),
        "decision": {w: asdict(d) for w, d in paper_filter.decision.items()},
        "provenance": paper_filter.provenance,
    }


def profile_to_dict(profile: Profile) -> dict[str, Any]:
    """The JSON form of a profile."""
    return {
        "name": profile.name,
        "model": asdict(profile.model),
        "decision": {w: asdict(d) for w, d in profile.decision.items()},
        "use_gyro": profile.use_gyro,
        "paper_filter": paper_filter_to_dict(profile.paper_filter),
        "accel_threshold": asdict(profile.accel_threshold),
        "beta_threshold": asdict(profile.beta_threshold),
        "cusum": asdict(profile.cusum),
        "clock": asdict(profile.clock),
        "features": asdict(profile.features),
        "logistic": asdict(profile.logistic),
        "risk": profile.risk.to_dict() if profile.risk is not None else None,
        **{
            key: getattr(profile, key).to_dict()
            for key in (
                "risk_wheels",
                "stranded",
                "speed_aid",
                "wheel_dob",
                "force_observer",
                "sensor",
            )
            if getattr(profile, key) is not None
        },
        **{
            key: asdict(getattr(profile, key))
            for key in ("wheel_features", "wheel_logistic")
            if getattr(profile, key) is not None
        },
        "provenance": profile.provenance,
    }


def load_profile(name_or_path: str | os.PathLike[str]) -> Profile:
    """A built-in profile by name ("synthetic", "paddysim") or a profile JSON file.

    Raises:
        ValueError: unknown name, unreadable file, bad JSON or unknown fields (one line).
    """
    text = str(name_or_path)
    if text == "synthetic":
        return Profile(name="synthetic", provenance={"source": "code defaults, docs/detector.md"})
    path = PROFILE_DIR / f"{text}.json" if text in BUILTIN else Path(text)
    if not path.is_file():
        raise ProfileError(
            f"unknown profile {text!r}: not one of {', '.join(BUILTIN)} and no such file"
        )
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:  # JSON and UTF-8 errors: ValueError
        raise ProfileError(f"profile {path}: cannot read: {_one_line(exc)}") from None
    if not isinstance(data, dict):
        raise ProfileError(f"profile {path}: expected a JSON object")
    try:
        return profile_from_dict(data)
    except ProfileError as exc:
        raise ProfileError(f"{path.name}: {exc}") from None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]


def save_profile(profile: Profile, path: str | os.PathLike[str]) -> None:
    """Write a profile as JSON (atomically)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(profile_to_dict(profile), indent=2, sort_keys=True) + "\n")
