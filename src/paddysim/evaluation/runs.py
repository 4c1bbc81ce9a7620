"""Run detectors on trial files and score them (``paddysim score``, ``replicate``).

Each detector runs on the recorded IMU trace, read back from the MCAP file exactly as a
real recording would be, and is scored against the trial's ground truth
(:mod:`paddysim.evaluation.metrics`); :func:`score_files` also runs the clock baseline on
every trial, for every score's margin over it.  Trials are scored in worker processes
when asked; a corrupt trial is skipped with a warning.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from detector.assessment.step import TraceAssessor
from detector.decision import Detection, run_online
from detector.estimation.force_observer import ForceObserverParams, estimate_force
from detector.estimation.sensor_correction import corrected
from detector.estimation.speed_ekf import estimate_speed_aided, force_estimate
from detector.io import ReadOptions, read_trace
from detector.pipeline import CLOCK_METHOD, WHEEL_METHODS, detect, make_detector
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import MOTOR_ON_LEVEL
from paddysim.evaluation.force_quality import (
    FORCE_OBSERVER,
    SPEED_AIDED_EKF,
    ForceQuality,
    cleared_time,
    force_quality,
    robot_mass_kg,
)
from paddysim.evaluation.metrics import (
    MethodScore,
    ScoringParams,
    TrialScore,
    aggregate,
    score_trial,
    stranded_now_hit,
    with_clock_margin,
)
from paddysim.evaluation.plugin import TIME_LIMIT_S, PluginError, cached_factory, run_plugin
from paddysim.evaluation.push_onset import trial_push_onset
from paddysim.evaluation.risk_scoring import stranding_fire_time
from paddysim.trial.record import NoTrialMetadata, TrialRecord

# -- running detectors on trial files ---------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TrialFile:
    """A trial recording with its ground truth.

    ``labelled``: the truth comes from a labels file (:mod:`paddysim.evaluation.labels`),
    not from simulator metadata: the recording is read like ``paddysim detect`` reads it
    (``fmt`` "auto", ``options``), and the measures that need the simulator's ground
    truth (the stranding rule's time, the collision-force estimate) are left out.
    """

    trial: str
    path: Path
    height_mm: float
    t_contact_s: float | None
    stranded: bool | None = None
    labelled: bool = False
    fmt: str = "mcap"
    options: ReadOptions | None = None


def trial_file(path: str | Path, trial: str | None = None) -> TrialFile:
    """Read a trial's ground truth from its MCAP metadata (:meth:`TrialRecord.from_file`;
    ValueError when absent)."""
    p = Path(path)
    try:
        record = TrialRecord.from_file(p, ground_truth=False)
    except NoTrialMetadata:
        raise ValueError(
            f"{p}: no paddysim.trial metadata (not a simulated trial?); score other "
            "recordings with --labels"
        ) from None
    return TrialFile(
        trial=trial or p.stem,
        path=p,
        height_mm=record.height_mm,
        t_contact_s=record.t_contact_s,
        stranded=record.stranded,
    )


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """One detector to score: a registered ``method`` with its wavelet and mode, or a
    plug-in (see :mod:`paddysim.evaluation.plugin`; then ``method`` is its spec): its ``plugin``
    spec ``MODULE:FACTORY`` (imported where the trial is scored, so worker processes can
    run it) and/or an already loaded ``factory``."""

    method: str
    wavelet: str = DEFAULT_WAVELET
    mode: str = "offline"
    factory: Callable[[], Any] | None = None
    plugin: str | None = None  # "MODULE:FACTORY" of a plug-in
    name: str | None = None  # the name in the output (default: ``method``)
    # s, a plug-in's limit per trial (paddysim.evaluation.plugin.TIME_LIMIT_S; None: none)
    time_limit_s: float | None = TIME_LIMIT_S

    @property
    def key(self) -> str:
        """The name of this detector in the scores."""
        return self.name or self.method

    @property
    def is_plugin(self) -> bool:
        """Whether this is a plug-in detector (not a registered method)."""
        return self.factory is not None or self.plugin is not None

    def plugin_factory(self) -> Callable[[], Any]:
        """The plug-in's factory: the loaded one, else imported (once per process)."""
        if self.factory is not None:
            return self.factory
        assert self.plugin is not None, "not a plug-in"
        return cached_factory(self.plugin)


@dataclass(frozen=True, kw_only=True)
class ScoreReport:
    """Everything :func:`score_files` measured.

    Attributes:
        methods: one aggregate per run spec, in the given order.
        per_trial: method -> its trial scores.
        estimation: per trial, the estimated vs true collision force (None: not asked).
        skipped: one line per trial that could not be scored.
        n_files: trials given.
    """

    methods: list[MethodScore]
    per_trial: dict[str, list[TrialScore]]
    estimation: list[ForceQuality] | None
    skipped: list[str]
    n_files: int

    def by_method(self) -> dict[str, MethodScore]:
        """Method name -> aggregate."""
        return {m.method: m for m in self.methods}


def drive_time_s(motor: np.ndarray | None, dt: float) -> float | None:
    """Motor-on duration of a trace, s (samples with u_m > MOTOR_ON_LEVEL times the interval dt)."""
    if motor is None:
        return None
    return float(np.count_nonzero(np.asarray(motor) > MOTOR_ON_LEVEL) * dt)


def strand_time(truth: TrialRecord) -> float | None:
    """When a trial's ground-truth stranding rule first fires, s (None: never, or the
    record has no motor schedule or no ground truth)."""
    if truth.motor_on_s is None or truth.motor_off_s is None or truth.gt is None:
        return None
    return stranding_fire_time(dict(truth.gt), truth.motor_on_s, truth.motor_off_s)


def push_estimates(trace: Any, profile: Profile | None, mass_kg: float) -> dict[str, Any]:
    """The wheel-aware push estimates of a trace, N (name -> series at the IMU times):
    the force observer and, with the profile's ``speed_aid``, the speed-aided EKF's
    ``m beta v``; {} without wheel channels."""
    if trace.wheels is None:
        return {}
    params = profile.force_observer if profile is not None else None
    out = {FORCE_OBSERVER: estimate_force(trace, params or ForceObserverParams())}
    if profile is not None and profile.speed_aid is not None:
        est = estimate_speed_aided(
            trace, profile.model, profile.speed_aid, use_gyro=profile.use_gyro
        )
        out[SPEED_AIDED_EKF] = force_estimate(est, mass_kg)
    return out


def _estimation(
    tf: TrialFile, truth: TrialRecord, result: Any, trace: Any, profile: Profile | None
) -> ForceQuality | None:
    mass = robot_mass_kg({"parameters": truth.parameters})
    if mass is None or result is None or result.estimates is None:
        return None
    gt = dict(truth.gt or {})
    t = result.estimates.t
    others = push_estimates(trace, profile, mass) if tf.t_contact_s is not None else {}
    return force_quality(
        trial=tf.trial,
        height_mm=tf.height_mm,
        t=t,
        states=result.estimates.x,
        mass_kg=mass,
        gt=gt,
        had_contact=tf.t_contact_s is not None,
        t_contact_s=tf.t_contact_s,
        t_cleared_s=cleared_time(gt, dict(truth.parameters)),
        others={name: np.interp(t, trace.t, x) for name, x in others.items()},
    )


def _push_onset(tf: TrialFile, truth: TrialRecord | None) -> float | None:
    """The trial's sustained-push onset, s (:mod:`paddysim.evaluation.push_onset`; None:
    no contact, no ground truth or no robot mass recorded)."""
    if truth is None or truth.gt is None or tf.t_contact_s is None:
        return None
    mass = robot_mass_kg({"parameters": truth.parameters})
    return None if mass is None else trial_push_onset(dict(truth.gt), tf.t_contact_s, mass)


def decides_at_end(run: RunSpec, profile: Profile | None) -> bool:
    """The run's method decides once the whole recording is in (offline mode, a method
    that is not causal: the paper's rule): it has no latency."""
    if run.is_plugin or run.mode != "offline":
        return False
    return not getattr(
        make_detector(run.method, wavelet=run.wavelet, profile=profile), "causal", False
    )


def clock_detections(trace: Any, profile: Profile | None) -> tuple[Detection, ...]:
    """The clock baseline's detections on ``trace`` (the profile's delay; online and
    offline are the same: one alarm ``delay_s`` after motor start)."""
    return run_online(make_detector(CLOCK_METHOD, profile=profile).online(trace.dt), trace)


def _score_one_trial(
    tf: TrialFile,
    runs: Sequence[RunSpec],
    params: ScoringParams,
    profile: Profile | None,
    estimation: bool,
) -> tuple[dict[str, TrialScore], ForceQuality | None]:
    """Every run spec on one trial; ValueError (not PluginError) = unusable trace."""
    trace = corrected(read_trace(tf.path, tf.fmt, tf.options or ReadOptions()), profile)
    assessor = TraceAssessor(trace, profile)
    risk = assessor.risk if assessor.risk_model is not None else None
    ground_truth = not tf.labelled and (risk is not None or assessor.judged) and tf.stranded
    # a simulated trial's truth: the stranding time, the push onset, the force estimate
    truth = None if tf.labelled else TrialRecord.from_file(tf.path)
    t_strand = strand_time(truth) if ground_truth and truth is not None else None
    common = {
        "drive_s": drive_time_s(trace.motor, trace.dt),
        "stranded": tf.stranded,
        "dt_s": trace.dt,
        "t_push_s": _push_onset(tf, truth),
    }
    out: dict[str, TrialScore] = {}
    first_result = None
    for run in runs:
        if run.is_plugin:
            detections = run_plugin(
                run.plugin_factory(),
                trace,
                spec=run.method,
                trial=tf.trial,
                time_limit_s=run.time_limit_s,
            )
        elif run.method in WHEEL_METHODS and trace.wheels is None:
            continue  # a wheel-aware method has nothing to run on: not scored on this trial
        else:
            result = detect(
                trace, method=run.method, wavelet=run.wavelet, mode=run.mode, profile=profile
            )
            first_result = first_result or result
            detections = result.detections
            if decides_at_end(run, profile):  # its decision time is the recording's end
                detections = tuple(replace(d, t_decision_s=math.nan) for d in detections)
        out[run.key] = score_trial(
            tf.trial,
            tf.height_mm,
            tf.t_contact_s,
            detections,
            params,
            t_strand_s=t_strand,
            risk=risk if run.mode == "online" else None,
            **common,
        )
    clock = clock_detections(trace, profile)
    ref = score_trial(tf.trial, tf.height_mm, tf.t_contact_s, clock, params, **common)
    out = {key: with_clock_margin(s, ref) for key, s in out.items()}
    stranded = assessor.stranded_now()
    if stranded.judged:
        now = stranded.t_stranded_s
        hit_now = stranded_now_hit(tf.stranded, now, t_strand)
        out = {
            key: replace(s, t_stranded_now_s=now, stranded_now_hit=hit_now)
            for key, s in out.items()
        }
    quality = None
    if estimation and not tf.labelled:
        if first_result is None:
            first_result = detect(trace, method="paper", mode="offline", profile=profile)
        assert truth is not None  # read above: estimation on a simulated trial
        quality = _estimation(tf, truth, first_result, trace, profile)
    return out, quality


def _score_or_skip(
    tf: TrialFile,
    *,
    runs: Sequence[RunSpec],
    params: ScoringParams,
    profile: Profile | None,
    estimation: bool,
) -> tuple[dict[str, TrialScore], ForceQuality | None] | str:
    """:func:`_score_one_trial`, or the reason (text) why the trial cannot be scored."""
    try:
        return _score_one_trial(tf, runs, params, profile, estimation)
    except PluginError:
        raise
    except ValueError as exc:  # ReadError is a ValueError; so is the pipeline's refusal
        return str(exc)


def _for_worker(run: RunSpec) -> RunSpec:
    """``run`` as sent to a worker process: a plug-in by its spec (imported there)."""
    if not run.is_plugin:
        return run
    if run.plugin is None:
        raise ValueError(
            f"{run.key}: scoring in worker processes needs the plug-in's MODULE:FACTORY "
            "spec (RunSpec.plugin), not only a loaded factory"
        )
    return replace(run, factory=None)


class WorkerDied(PluginError):
    """A scoring worker process ended while scoring a trial (a plug-in that crashed or
    killed its process, or the machine's memory ran out)."""


def _worker_result(future: Any, tf: TrialFile) -> Any:
    """The outcome of ``tf``'s job; :class:`WorkerDied` naming the trial when its worker
    process died (the first unfinished trial in order: trials are handed out in order)."""
    try:
        return future.result()
    except BrokenProcessPool:
        raise WorkerDied(
            f"a scoring worker process died while scoring trial {tf.trial} (a plug-in "
            "that crashed or ended its process?); no scores were written"
        ) from None


def score_files(
    files: Iterable[TrialFile],
    runs: Sequence[RunSpec],
    *,
    params: ScoringParams | None = None,
    profile: Profile | None = None,
    estimation: bool = True,
    progress: bool = False,
    workers: int = 1,
) -> ScoreReport:
    """Run each detector of ``runs`` on each trial and score it.

    ``estimation``: also compare the EKF's collision force with the true ridge force
    (:mod:`paddysim.evaluation.force_quality`; the profile's EKF, as the paper's rule runs it).
    Unreadable or unusable trials are skipped (one line each in ``skipped``); a plug-in
    detector that fails raises :class:`paddysim.evaluation.plugin.PluginError`.  ``workers`` > 1
    scores trials in parallel processes (same results); each worker imports a plug-in by
    its ``plugin`` spec, so a plug-in run with only a ``factory`` is refused there
    (ValueError).
    """
    p = params if params is not None else ScoringParams()
    items = list(files)
    parallel = workers > 1 and len(items) > 1
    if parallel:
        runs = [_for_worker(r) for r in runs]
    per_method: dict[str, list[TrialScore]] = {r.key: [] for r in runs}
    quality: list[ForceQuality] = []
    skipped: list[str] = []
    job = functools.partial(
        _score_or_skip, runs=runs, params=p, profile=profile, estimation=estimation
    )
    with contextlib.ExitStack() as stack:
        if parallel:
            pool = stack.enter_context(ProcessPoolExecutor(min(workers, len(items))))
            stack.callback(pool.shutdown, wait=True, cancel_futures=True)  # first error: stop
            futures = [pool.submit(job, tf) for tf in items]
            results: Iterable[Any] = (
                _worker_result(f, tf) for f, tf in zip(futures, items, strict=True)
            )
        else:
            results = map(job, items)
        if progress:
            from tqdm import tqdm

            results = tqdm(results, total=len(items), desc="scoring", unit="trial", leave=False)
        for tf, outcome in zip(items, results, strict=True):
            if isinstance(outcome, str):
                skipped.append(f"{tf.trial}: {outcome}")
                continue
            scores, q = outcome
            for method, s in scores.items():
                per_method[method].append(s)
            if q is not None:
                quality.append(q)
    aggregates = [aggregate(r.key, r.wavelet, r.mode, per_method[r.key]) for r in runs]
    return ScoreReport(
        methods=aggregates,
        per_trial=per_method,
        estimation=quality if estimation else None,
        skipped=skipped,
        n_files=len(items),
    )


def trial_rows(per_trial: Mapping[str, Sequence[TrialScore]]) -> list[dict[str, Any]]:
    """Flat rows (method + every TrialScore field) for a CSV file."""
    return [{"method": m, **asdict(s)} for m, scores in per_trial.items() for s in scores]


def has_wheel_channels(tf: TrialFile) -> bool:
    """Whether the recording of ``tf`` carries wheel channels (False when unreadable: the
    scorer reports it when it scores the trial)."""
    try:
        return read_trace(tf.path, tf.fmt, tf.options or ReadOptions()).wheels is not None
    except ValueError:
        return False
