"""Entry point of the detector for the CLI and the scoring: trace in, detections out.

    result = detect(trace, method="paper", wavelet="paul", mode="offline")
    plot(result, trace, "fig7.png", t_contact_s=5.2)

Methods: "paper" (the paper's two-accelerometer EKF + wavelet band powers + its Table 3
rule, :mod:`detector.decision.paper_filter`), "paper-gyro" (the same rule on the gyro-aided,
likelihood-identified filter), "beta-threshold", "accel-threshold" and "cusum" (see
:mod:`detector.decision.baselines`), the fast online classifier "logistic"
(:mod:`detector.decision.logistic`), its wheel-aware counterpart "wheel-logistic" (IMU and
wheel channels with the lobe-phase pattern removed, :mod:`detector.decision.wheel_logistic`),
"clock", the negative control that senses nothing (one alarm a fixed delay after motor
start), and "wheel-dob", the wheel disturbance observer (:mod:`detector.decision.wheel_dob`:
motor torque minus the lobe-phase model's, for recordings with wheel channels), each
registered in :data:`METHOD_REGISTRY`
(name -> constructor; :func:`make_detector` builds from it).
Modes: "offline" (whole trace) and "online" (the causal detector fed sample by
sample). The series in the result (estimates and band powers) are always computed
over the whole trace, for plots and scoring; online detections never use them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from detector.decision import DecisionParams, DetectionResult, Detector, motor_edges, run_online
from detector.decision.baselines import (
    AccelThresholdDetector,
    BetaThresholdDetector,
    ClockDetector,
    CusumDetector,
)
from detector.decision.logistic import LogisticDetector
from detector.decision.paper_filter import PaperFilter
from detector.decision.paper_rule import PaperDetector
from detector.decision.wheel_dob import WheelDobDetector
from detector.decision.wheel_logistic import WHEEL_METHOD, WheelLogisticDetector
from detector.estimation.model import ModelParams
from detector.profiles import Profile
from detector.sensor import IMU_RATE_HZ
from detector.spectral.wavelets import DEFAULT_WAVELET, WAVELET_NAMES, get_wavelet
from detector.trace import MOTOR_ON_LEVEL, ImuTrace

#: The best online method for IMU-only recordings (held-out scores in docs/detector.md):
#: ``paddysim detect --mode online`` and ``paddysim score --mode online`` without
#: ``--method``.  The offline default stays the paper's rule.
DEFAULT_ONLINE_METHOD = "logistic"
#: The online default for recordings with wheel channels, when the profile has its
#: trained ``wheel_logistic`` section (:func:`default_method`).
DEFAULT_WHEEL_ONLINE_METHOD = WHEEL_METHOD
DEFAULT_OFFLINE_METHOD = "paper"
#: The negative control every method's score is compared with (``detector.decision.baselines``).
CLOCK_METHOD = "clock"
#: The wheel disturbance (momentum) observer, the anchor of the wheel-aware methods
#: (:mod:`detector.decision.wheel_dob`; recordings with wheel channels).
WHEEL_DOB_METHOD = "wheel-dob"
MODES = ("offline", "online")
PAPER_DT_S = 1.0 / IMU_RATE_HZ  # s, the paper's sample interval (the thresholds' rate)
#: Most samples a trace may have (1.8 h at 20 Hz): the offline wavelet transform and the
#: series hold all of them, about 0.9 GB and 12 s at this length (measured, 2 cores); a
#: 10 h recording would need several GB.
MAX_TRACE_SAMPLES = 131_072
_UNIFORM_RTOL = 0.01  # 1, largest relative deviation of a sample interval from dt


def default_method(mode: str, *, has_wheels: bool = False, profile: Profile | None = None) -> str:
    """The method used without ``--method`` in ``mode`` ("offline": the paper's rule,
    "online": the best online method: :data:`DEFAULT_WHEEL_ONLINE_METHOD` for a recording
    with wheel channels (``has_wheels``) under a profile with a ``wheel_logistic``
    section, else :data:`DEFAULT_ONLINE_METHOD`); ValueError for an unknown mode."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    if mode == "offline":
        return DEFAULT_OFFLINE_METHOD
    if has_wheels and profile is not None and profile.wheel_logistic is not None:
        return DEFAULT_WHEEL_ONLINE_METHOD
    return DEFAULT_ONLINE_METHOD


@dataclass(frozen=True, kw_only=True)
class MethodArgs:
    """What a method's constructor gets: :func:`make_detector`'s arguments with the
    profile's defaults filled in (see :class:`Method`).

    Attributes:
        wavelet: the mother wavelet.
        model: the filter's robot model (None: the code defaults).
        decision: the paper rule's thresholds (None: the code defaults).
        use_gyro: add the gyro's pitch-rate row to the EKF.
        profile: the profile, for the method's own section (None: the code defaults).
    """

    wavelet: str
    model: ModelParams | None
    decision: DecisionParams | None
    use_gyro: bool
    profile: Profile | None


@dataclass(frozen=True, kw_only=True)
class Method:
    """A registered detection method (:data:`METHOD_REGISTRY`).

    Attributes:
        build: the constructor, from the resolved :class:`MethodArgs`.
        paper_filter: the model and rule come from the profile's ``paper_filter``
            section (the paper's two-accelerometer filter: no gyro unless
            ``use_gyro=True`` is given); else from its top-level ``model``, ``decision``
            and ``use_gyro``.
        gyro: ``use_gyro=None`` means the gyro row (else: the profile's choice).
        rule: the method runs the paper's rule (and takes its ``DecisionParams``).
        wheels: the method needs the wheel channels (it refuses a recording without).
    """

    build: Callable[[MethodArgs], Detector]
    paper_filter: bool = False
    gyro: bool = False
    rule: bool = False
    wheels: bool = False


def _section(profile: Profile | None, name: str) -> Any:
    """The profile's parameter section ``name`` (None without a profile: code defaults)."""
    return getattr(profile, name) if profile is not None else None


def _ekf_kw(a: MethodArgs) -> dict[str, Any]:
    return {"model": a.model, "wavelet": a.wavelet, "use_gyro": a.use_gyro}


def _rule(name: str) -> Callable[[MethodArgs], Detector]:
    def build(a: MethodArgs) -> Detector:
        return PaperDetector(
            model=a.model, decision=a.decision, wavelet=a.wavelet, use_gyro=a.use_gyro, name=name
        )

    return build


#: Method name -> its constructor and where its parameters come from: the one list of
#: the detector's methods (:data:`METHODS` is its keys, in this order).
METHOD_REGISTRY: dict[str, Method] = {
    "paper": Method(build=_rule("paper"), paper_filter=True, rule=True),
    "paper-gyro": Method(build=_rule("paper-gyro"), gyro=True, rule=True),
    "beta-threshold": Method(
        build=lambda a: BetaThresholdDetector(
            **_ekf_kw(a), params=_section(a.profile, "beta_threshold")
        )
    ),
    "accel-threshold": Method(
        build=lambda a: AccelThresholdDetector(
            **_ekf_kw(a), params=_section(a.profile, "accel_threshold")
        )
    ),
    "cusum": Method(
        build=lambda a: CusumDetector(**_ekf_kw(a), params=_section(a.profile, "cusum"))
    ),
    "logistic": Method(
        build=lambda a: LogisticDetector(
            **_ekf_kw(a),
            params=_section(a.profile, "logistic"),
            features=_section(a.profile, "features"),
        )
    ),
    WHEEL_METHOD: Method(
        build=lambda a: WheelLogisticDetector(
            **_ekf_kw(a),
            params=_section(a.profile, "wheel_logistic"),
            features=_section(a.profile, "wheel_features"),
        ),
        wheels=True,
    ),
    CLOCK_METHOD: Method(
        build=lambda a: ClockDetector(**_ekf_kw(a), params=_section(a.profile, "clock"))
    ),
    WHEEL_DOB_METHOD: Method(
        build=lambda a: WheelDobDetector(**_ekf_kw(a), params=_section(a.profile, "wheel_dob")),
        wheels=True,
    ),
}
METHODS = tuple(METHOD_REGISTRY)
#: The methods that run the paper's rule (and take its ``DecisionParams``).
RULE_METHODS = tuple(name for name, m in METHOD_REGISTRY.items() if m.rule)
#: The methods that need the wheel channels.
WHEEL_METHODS = tuple(name for name, m in METHOD_REGISTRY.items() if m.wheels)


def _resolve(
    spec: Method,
    wavelet: str,
    model: ModelParams | None,
    decision: DecisionParams | None,
    use_gyro: bool | None,
    profile: Profile | None,
) -> MethodArgs:
    """The arguments of ``spec``'s constructor: the explicit ones, else the profile's."""
    if spec.paper_filter:
        pf = profile.paper_filter if profile is not None else PaperFilter()
        return MethodArgs(
            wavelet=wavelet,
            model=model if model is not None else pf.model,
            decision=decision if decision is not None else pf.decision_for(wavelet),
            use_gyro=bool(use_gyro),
            profile=profile,
        )
    if spec.gyro:  # the gyro row unless switched off explicitly
        use_gyro = True if use_gyro is None else use_gyro
    if profile is not None:
        model = model if model is not None else profile.model
        decision = decision if decision is not None else profile.decision_for(wavelet)
        use_gyro = profile.use_gyro if use_gyro is None else use_gyro
    return MethodArgs(
        wavelet=wavelet, model=model, decision=decision, use_gyro=bool(use_gyro), profile=profile
    )


def make_detector(
    method: str,
    *,
    wavelet: str = DEFAULT_WAVELET,
    model: ModelParams | None = None,
    decision: DecisionParams | None = None,
    use_gyro: bool | None = None,
    profile: Profile | None = None,
) -> Detector:
    """The detector called ``method`` (one of :data:`METHODS`, built by its
    :data:`METHOD_REGISTRY` entry).

    ``profile`` (:mod:`detector.profiles`) supplies every parameter not given explicitly:
    the model, the rule for ``wavelet``, ``use_gyro``, the baselines' thresholds and the
    clock's delay.  Method "paper" takes them from the profile's ``paper_filter`` (X' and
    Z' only: no gyro unless ``use_gyro=True`` is given explicitly); "paper-gyro" (with the
    gyro unless ``use_gyro=False`` is given) and the EKF baselines from its top-level
    model.  Without a profile the code defaults apply (the "synthetic" profile).
    """
    spec = METHOD_REGISTRY.get(method)
    if spec is None:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    return spec.build(_resolve(spec, wavelet, model, decision, use_gyro, profile))


def _check_trace(trace: ImuTrace) -> list[str]:
    """Raise ValueError for unusable traces; return warnings for questionable ones."""
    if trace.motor is None:
        raise ValueError(
            "the trace has no motor command u_m: give the motor start/stop times "
            "(e.g. --motor-on/--motor-off) so the detector knows the motor edges"
        )
    if trace.n < 2:
        raise ValueError(f"the trace has {trace.n} sample(s); the detector needs a series")
    if trace.n > MAX_TRACE_SAMPLES:
        raise ValueError(
            f"the trace has {trace.n} samples ({trace.n * trace.dt:.0f} s); the detector takes "
            f"at most {MAX_TRACE_SAMPLES} (its wavelet transform holds the whole series in "
            "memory: about 0.9 GB at the limit); cut the recording into runs"
        )
    steps = np.diff(trace.t)
    dt = trace.dt
    if not (dt > 0.0) or np.max(np.abs(steps - dt)) > _UNIFORM_RTOL * dt:
        raise ValueError(
            f"the trace is not uniformly sampled (intervals {steps.min():.4g}-"
            f"{steps.max():.4g} s); resample it to a uniform grid first"
        )
    warnings: list[str] = []
    if abs(dt - PAPER_DT_S) > _UNIFORM_RTOL * PAPER_DT_S:
        warnings.append(
            f"sample interval {dt:g} s differs from the paper's {PAPER_DT_S} s: "
            "the decision thresholds were tuned at 20 Hz"
        )
    if trace.motor_inferred:
        warnings.append("the motor command was inferred, not recorded: edges may be off")
    if not np.any(trace.motor > MOTOR_ON_LEVEL):
        warnings.append("the motor is never on: no collision can be decided")
    edges = motor_edges(trace.t, trace.motor)
    if edges.size == 0 and np.all(trace.motor > MOTOR_ON_LEVEL):
        warnings.append("the motor is on for the whole trace: its start is not in the data")
    return warnings


def detect(
    trace: ImuTrace,
    *,
    method: str = "paper",
    wavelet: str = DEFAULT_WAVELET,
    mode: str = "offline",
    model: ModelParams | None = None,
    decision: DecisionParams | None = None,
    use_gyro: bool | None = None,
    profile: Profile | None = None,
) -> DetectionResult:
    """Detect collisions in ``trace``.

    Args:
        trace: uniformly sampled IMU trace with its motor command u_m (sensor-frame
            specific force in m/s^2, angular rate in rad/s).
        method: one of :data:`METHODS`.
        wavelet: "paul", "morlet" or "mexhat" (the paper's rule and the band powers).
        mode: "offline" or "online".
        model: robot model (default ``ModelParams()``: placeholders, re-identify them
            with :func:`detector.estimation.identify.identify`).
        decision: thresholds of the paper's rule (default: tuned per mother wavelet).
        use_gyro: add the gyro's pitch rate to the EKF's measurements (None: the
            method's choice: never for "paper", always for "paper-gyro", the profile's for
            the others).
        profile: a parameter set of :mod:`detector.profiles` for everything not given.

    Raises:
        ValueError: unknown method, mode or wavelet; no motor command; a trace that is
            not uniformly sampled, too short for the 8 s band, or not finite.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    if wavelet not in WAVELET_NAMES:
        get_wavelet(wavelet)  # raises the one-line error
    det = make_detector(
        method, wavelet=wavelet, model=model, decision=decision, use_gyro=use_gyro, profile=profile
    )
    warnings = _check_trace(trace)
    if decision is not None and method not in RULE_METHODS:
        warnings.append(f"decision parameters apply to the paper's rule only, not to {method}")
    offline = det.detect(trace)  # the estimates and series, computed once
    if mode == "offline" or getattr(det, "causal", False):
        detections = offline.detections  # a causal detector's offline run is its online one
    else:
        detections = run_online(det.online(trace.dt), trace)
    return DetectionResult(
        method=method,
        wavelet=wavelet,
        mode=mode,
        detections=detections,
        estimates=offline.estimates,
        series=offline.series,
        warnings=tuple(warnings) + offline.warnings,
    )


def plot(
    result: DetectionResult,
    trace: ImuTrace,
    out_path: str | os.PathLike[str],
    *,
    t_contact_s: float | None = None,
) -> Path:
    """Draw the paper's Fig. 7 layout for ``result`` (PNG, written atomically)."""
    from detector.spectral.figures import plot_collision_analysis  # matplotlib only when plotting

    s = result.series
    edges = motor_edges(s["t"], s["motor"]) if "motor" in s else np.array([])
    on = [e for e in edges if s["motor"][np.searchsorted(s["t"], e)] > MOTOR_ON_LEVEL]
    off = [e for e in edges if s["motor"][np.searchsorted(s["t"], e)] <= MOTOR_ON_LEVEL]
    return plot_collision_analysis(
        s["t"],
        a_x_meas=s.get("a_x_meas", np.asarray(trace.accel[:, 0], dtype=float)),
        a_x_hat=s["a_x_hat"],
        beta_hat=s["beta_hat"],
        wavelet=result.wavelet,
        out_path=out_path,
        motor_on_s=on[0] if on else None,
        motor_off_s=off[-1] if off else None,
        detections_s=[d.t_collision_s for d in result.detections],
        t_contact_s=t_contact_s,
        title=f"{trace.source or 'trace'}: {result.method} ({result.mode})",
    )
