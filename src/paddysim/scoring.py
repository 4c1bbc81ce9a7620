"""Score collision detectors against the simulator's ground truth.

For each trial the detector runs on the recorded IMU trace (read back from the MCAP file,
exactly as a real recording would be) and its detections are matched to the true contact
time t_c (from the trial's ``paddysim.trial`` metadata record):

* a detection whose estimated collision time lies in
  ``[t_c - early_tolerance_s, t_c + late_tolerance_s]`` is a hit (the closest one if several);
* every other detection is a false alarm (all of them in a trial without contact);
* timing error = estimated collision time - t_c; latency = decision time - t_c (online mode:
  when the detector said so; offline: when the rule had the data it needed).

Times in s from the first IMU sample.  Results are plain dataclasses; ``paddysim score``
prints them, writes JSON/CSV and a figure, and can fail a CI job on thresholds.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from detector.detect import Detection
from detector.io import ReadOptions, read_trace
from detector.io.mcap_reader import read_trial_metadata
from detector.pipeline import detect
from detector.profiles import Profile


@dataclass(frozen=True, kw_only=True)
class ScoringParams:
    """Matching tolerances around the true contact time, s [design: the paper reads t_c
    from band-power peaks that are smeared over about a second]."""

    early_tolerance_s: float = 1.0  # s, a collision estimate this much before t_c still hits
    late_tolerance_s: float = 3.0  # s, ... and this much after


@dataclass(frozen=True, kw_only=True)
class TrialScore:
    """One detector on one trial (times in s from the first IMU sample; None: not defined)."""

    trial: str
    height_mm: float
    t_contact_s: float | None
    hit: bool
    t_collision_s: float | None
    t_decision_s: float | None
    timing_error_s: float | None
    latency_s: float | None
    false_alarms: int


@dataclass(frozen=True, kw_only=True)
class MethodScore:
    """Aggregate over trials for one (method, wavelet, mode)."""

    method: str
    wavelet: str
    mode: str
    trials: int
    contact_trials: int
    detection_rate: float | None  # hits / trials with contact
    false_alarm_trials: int  # trials with at least one false alarm
    false_alarms_per_trial: float
    timing_error_median_s: float | None
    timing_error_mean_abs_s: float | None
    latency_median_s: float | None
    latency_p90_s: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def match_detections(
    detections: Sequence[Detection], t_contact: float | None, params: ScoringParams
) -> tuple[Detection | None, int]:
    """The hit (or None) and the number of false alarms among ``detections``."""
    if t_contact is None:
        return None, len(detections)
    lo, hi = t_contact - params.early_tolerance_s, t_contact + params.late_tolerance_s
    inside = [d for d in detections if lo <= d.t_collision_s <= hi]
    if not inside:
        return None, len(detections)
    hit = min(inside, key=lambda d: abs(d.t_collision_s - t_contact))
    return hit, len(detections) - 1


def score_trial(
    trial: str,
    height_mm: float,
    t_contact: float | None,
    detections: Sequence[Detection],
    params: ScoringParams,
) -> TrialScore:
    """Score one detector's detections on one trial."""
    hit, false = match_detections(detections, t_contact, params)
    return TrialScore(
        trial=trial,
        height_mm=height_mm,
        t_contact_s=t_contact,
        hit=hit is not None,
        t_collision_s=None if hit is None else hit.t_collision_s,
        t_decision_s=None if hit is None else hit.t_decision_s,
        timing_error_s=None if hit is None else hit.t_collision_s - t_contact,  # type: ignore[operator]
        latency_s=None if hit is None else hit.t_decision_s - t_contact,  # type: ignore[operator]
        false_alarms=false,
    )


def _median(x: list[float]) -> float | None:
    return float(np.median(x)) if x else None


def aggregate(method: str, wavelet: str, mode: str, scores: Sequence[TrialScore]) -> MethodScore:
    """Summary statistics of one detector's trial scores."""
    contact = [s for s in scores if s.t_contact_s is not None]
    hits = [s for s in contact if s.hit]
    errors = [s.timing_error_s for s in hits if s.timing_error_s is not None]
    latencies = [s.latency_s for s in hits if s.latency_s is not None]
    return MethodScore(
        method=method,
        wavelet=wavelet,
        mode=mode,
        trials=len(scores),
        contact_trials=len(contact),
        detection_rate=len(hits) / len(contact) if contact else None,
        false_alarm_trials=sum(1 for s in scores if s.false_alarms > 0),
        false_alarms_per_trial=float(np.mean([s.false_alarms for s in scores])) if scores else 0.0,
        timing_error_median_s=_median(errors),
        timing_error_mean_abs_s=float(np.mean(np.abs(errors))) if errors else None,
        latency_median_s=_median(latencies),
        latency_p90_s=float(np.percentile(latencies, 90)) if latencies else None,
    )


@dataclass(frozen=True, kw_only=True)
class TrialFile:
    """A trial recording with its ground truth."""

    trial: str
    path: Path
    height_mm: float
    t_contact_s: float | None


def trial_file(path: str | Path, trial: str | None = None) -> TrialFile:
    """Read a trial's ground truth from its MCAP metadata (ValueError when absent)."""
    p = Path(path)
    meta = read_trial_metadata(p)
    if "summary" not in meta:
        raise ValueError(f"{p}: no paddysim.trial metadata (not a simulated trial?)")
    summary = meta["summary"]
    return TrialFile(
        trial=trial or p.stem,
        path=p,
        height_mm=float(summary.get("height_mm", float("nan"))),
        t_contact_s=summary.get("t_contact_s"),
    )


def score_files(
    files: Iterable[TrialFile],
    methods: Sequence[str],
    *,
    wavelet: str = "paul",
    mode: str = "offline",
    params: ScoringParams | None = None,
    profile: Profile | None = None,
    progress: bool = False,
) -> tuple[list[MethodScore], dict[str, list[TrialScore]], list[str]]:
    """Run each method on each trial; return the aggregates, the per-trial scores and
    one line per trial that could not be scored (unreadable or too short a trace)."""
    p = params if params is not None else ScoringParams()
    items = list(files)
    per_method: dict[str, list[TrialScore]] = {m: [] for m in methods}
    iterator: Iterable[TrialFile] = items
    if progress:
        from tqdm import tqdm

        iterator = tqdm(items, desc="scoring", unit="trial")
    skipped: list[str] = []
    for tf in iterator:
        try:
            trace = read_trace(tf.path, "mcap", ReadOptions())
        except ValueError as exc:  # ReadError is a ValueError
            skipped.append(f"{tf.trial}: {exc}")
            continue
        for method in methods:
            result = detect(trace, method=method, wavelet=wavelet, mode=mode, profile=profile)
            per_method[method].append(
                score_trial(tf.trial, tf.height_mm, tf.t_contact_s, result.detections, p)
            )
    aggregates = [aggregate(m, wavelet, mode, per_method[m]) for m in methods]
    return aggregates, per_method, skipped
