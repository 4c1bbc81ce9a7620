"""``paddysim replicate``: the paper's tank experiment in the simulator, figures and tables.

Runs the paper's trial set (ridge heights 0, 30, 40, 50, 55, 60 mm; 3 trials at 0 mm and
5 elsewhere, or N per height) as a resumable sweep in ``DIR/sweep`` (the sweep machinery:
same seeds, same resume rules, a progress bar) and writes into ``DIR``:

* ``fig4_acceleration.png``, ``fig5_angular_rate.png``: the IMU signals of one trial per
  height with the motor edges and the true contact (the paper's Fig. 4 and 5);
* ``fig6_mother_wavelets.png``: the three mother wavelets (Fig. 6);
* ``fig7_case{1,2,3}_*.png``: estimate, scalogram and band-averaged power of a_x and
  beta for a 0 mm trial, a 50 mm trial that did not strand and a 60 mm trial that did
  (Fig. 7; a stated fallback when no such trial exists);
* ``stranding.png`` and the stranding table beside the paper's;
* Table 3 measured from the data beside the paper's; the detection table of every
  method; the estimated-vs-true collision force; all tied together in ``report.md``
  (figures by relative path) and the raw numbers in ``scores.json``.

Table 3 measured (the paper's literal criterion, on method ``paper``: the paper's own
two-accelerometer filter): for each trial and event (motor start, collision = the true
contact, motor stop), "a_x peaks" = the 2-8 s band power of a_x has a local maximum at or
above the rule's ``accel_peak_db`` within ``peak_window_s`` of the event; "beta changes" =
the mean 0-1 s band power of beta over ``beta_window_s`` after the event (``beta_gap_s``
away) differs by at least the rule's ``beta_drop_db`` from the mean before it.  The
thresholds are the profile's paper filter's (the paper gives none).  Beside the counts, the
medians that explain each cell (peak height, beta change, the step of the measured X').
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import find_peaks

from detector.decision import DecisionParams, DetectionResult
from detector.fileio import atomic_path, new_directory
from detector.io import ReadOptions, read_trace
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from detector.trace import ImuTrace
from paddysim.errors import UsageError
from paddysim.evaluation.runs import RunSpec, ScoreReport, TrialFile, score_files
from paddysim.paper import PAPER_OUTCOMES, PAPER_TABLE3
from paddysim.replicate.figures import (
    FIG4_COLUMNS,
    FIG5_COLUMNS,
    TraceRow,
    motor_start_stop,
    plot_imu_grid,
)
from paddysim.replicate.report import TABLE3_MAJORITY, write_report
from paddysim.sweep.manifest import ManifestRow
from paddysim.sweep.plan import SweepSpec, spec_from_options
from paddysim.sweep.run import SweepResult, run_sweep
from paddysim.sweep.summary import outcome_table, plot_outcomes
from paddysim.trial.stamp import output_provenance

SWEEP_DIR = "sweep"
REPORT = "report.md"
SCORES_JSON = "scores.json"
FIG4 = "fig4_acceleration.png"
FIG5 = "fig5_angular_rate.png"
FIG6 = "fig6_mother_wavelets.png"
STRANDING = "stranding.png"
EVENTS = tuple(PAPER_TABLE3)


@dataclass(frozen=True, kw_only=True)
class ReplicateParams:
    """Choices of the replication (the paper's where it states them)."""

    wavelet: str = DEFAULT_WAVELET  # paper 4.2: the Paul wavelet was selected
    # s around an event in which an a_x band peak counts as "at" the event [design: the
    # rule's own onset search reaches 2 s before a peak; a change's 2-8 s power peaks
    # within about half the band's shortest period after it, margin 1 s before]
    peak_window_s: tuple[float, float] = (-1.0, 3.0)


@dataclass(frozen=True, kw_only=True)
class Case:
    """A finished trial with its trace and the paper's rule run offline on it."""

    row: ManifestRow
    trace: ImuTrace
    result: DetectionResult

    @property
    def height_mm(self) -> float:
        """Ridge height, mm."""
        return self.row.summary.height_mm


@dataclass(frozen=True, kw_only=True)
class EventResponse:
    """Table 3 measured for one event: trials where it applies, the yes counts, and the
    medians over those trials that explain them (None without trials).

    Attributes:
        event: "motor start", "collision" or "motor stop".
        trials: trials where the event happened and both beta windows fit.
        accel_peaks: trials whose a_x 2-8 s band power peaks at the event.
        beta_changes: trials whose beta 0-1 s band power changes across it.
        accel_peak_db_median: highest a_x band-power peak in the window, dB re var(a_x)
            (-inf for a trial without a peak there).
        beta_change_db_median: |after - before| of the mean beta band power, dB.
        x_step_mps2_median: |after - before| of the mean measured X', m/s^2 (the same
            windows as beta's): the level change that gravity's -g sin(theta) puts into X'.
    """

    event: str
    trials: int
    accel_peaks: int
    beta_changes: int
    accel_peak_db_median: float | None = None
    beta_change_db_median: float | None = None
    x_step_mps2_median: float | None = None

    def measured(self) -> tuple[bool, bool] | None:
        """(a_x peaks, beta changes) as Table 3 cells: yes when at least
        :data:`TABLE3_MAJORITY` of the trials show it (None without trials)."""
        if not self.trials:
            return None
        return (
            self.accel_peaks / self.trials >= TABLE3_MAJORITY,
            self.beta_changes / self.trials >= TABLE3_MAJORITY,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the counts, the medians, the measured and the paper's cells."""
        cells = self.measured()
        paper = PAPER_TABLE3[self.event]
        return {
            **{k: _finite_or_none(v) for k, v in asdict(self).items()},
            "measured": None if cells is None else list(cells),
            "paper": list(paper),
            "agrees": None
            if cells is None
            else [a == b for a, b in zip(cells, paper, strict=True)],
        }


@dataclass(frozen=True, kw_only=True)
class Fig7Case:
    """One Fig. 7 case: its label, the trial, the file and the fallback note (or "")."""

    label: str
    case: Case
    file: str
    note: str = ""


@dataclass(frozen=True, kw_only=True)
class ReplicateResult:
    """What :func:`run_replicate` wrote."""

    out_dir: Path
    report: Path
    figures: list[Path]
    sweep: SweepResult
    scores: ScoreReport
    table3: list[EventResponse]
    cases: list[Case] = field(default_factory=list)
    fig7: list[Fig7Case] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def event_times(trace: ImuTrace, t_contact_s: float | None) -> dict[str, float | None]:
    """Times of the Table 3 events in ``trace``, s (None when the event is absent)."""
    on, off = motor_start_stop(trace)
    return {"motor start": on, "collision": t_contact_s, "motor stop": off}


def accel_peak_height(
    t: np.ndarray, accel_db: np.ndarray, t_event: float, window: tuple[float, float]
) -> float:
    """Height (dB) of the highest local maximum of the a_x band power (dB, shape (N,))
    within ``window`` (s) of ``t_event`` (s); -inf when there is none."""
    peaks, _ = find_peaks(np.nan_to_num(accel_db, nan=-np.inf))
    times = t[peaks]
    sel = peaks[(times >= t_event + window[0]) & (times <= t_event + window[1])]
    return float(np.max(accel_db[sel])) if sel.size else -math.inf


def accel_peak_at(
    t: np.ndarray, accel_db: np.ndarray, t_event: float, window: tuple[float, float], min_db: float
) -> bool:
    """Whether the a_x band power (dB) has a peak >= ``min_db`` within ``window`` of t_event."""
    return accel_peak_height(t, accel_db, t_event, window) >= min_db


def _windows(
    t: np.ndarray, t_event: float, decision: DecisionParams
) -> tuple[np.ndarray, np.ndarray] | None:
    """Masks of the before / after windows of the rule around ``t_event`` (None when one is
    shorter than ``min_window_s``)."""
    gap, width = decision.beta_gap_s, decision.beta_window_s
    before = (t >= t_event - gap - width) & (t < t_event - gap)
    after = (t > t_event + gap) & (t <= t_event + gap + width)
    dt = float(np.median(np.diff(t)))
    if min(before.sum(), after.sum()) * dt < decision.min_window_s:
        return None
    return before, after


def window_step(
    t: np.ndarray, x: np.ndarray, t_event: float, decision: DecisionParams
) -> float | None:
    """|mean of ``x`` after - mean before| ``t_event`` over the rule's beta windows (units
    of ``x``); None when a window is shorter than the rule's ``min_window_s``."""
    masks = _windows(t, t_event, decision)
    if masks is None:
        return None
    before, after = masks
    return abs(float(np.mean(x[after])) - float(np.mean(x[before])))


def beta_change_at(
    t: np.ndarray, beta_db: np.ndarray, t_event: float, decision: DecisionParams
) -> bool | None:
    """Whether the mean beta band power (dB) differs by >= beta_drop_db across t_event.

    None when a before/after window is shorter than the rule's ``min_window_s``.
    """
    change = window_step(t, beta_db, t_event, decision)
    return None if change is None else change >= decision.beta_drop_db


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if values else None


def measure_table3(
    cases: Sequence[Case], decision: DecisionParams, params: ReplicateParams
) -> list[EventResponse]:
    """Table 3 from the data (the paper's literal criterion, thresholds of ``decision``):
    per event, how many trials show each response, and the medians that explain it."""
    counts = {e: [0, 0, 0] for e in EVENTS}  # trials, accel peaks, beta changes
    measures: dict[str, tuple[list[float], list[float], list[float]]] = {
        e: ([], [], []) for e in EVENTS
    }
    for c in cases:
        s = c.result.series
        for event, t_event in event_times(c.trace, c.row.summary.t_contact_s).items():
            if t_event is None:
                continue
            change = window_step(s["t"], s["beta_band_power"], t_event, decision)
            if change is None:
                continue
            height = accel_peak_height(s["t"], s["accel_band_power"], t_event, params.peak_window_s)
            x_step = window_step(s["t"], s["a_x_meas"], t_event, decision)
            counts[event][0] += 1
            counts[event][1] += int(height >= decision.accel_peak_db)
            counts[event][2] += int(change >= decision.beta_drop_db)
            measures[event][0].append(height)
            measures[event][1].append(change)
            measures[event][2].append(float(x_step) if x_step is not None else math.nan)
    return [
        EventResponse(
            event=e,
            trials=n,
            accel_peaks=a,
            beta_changes=b,
            accel_peak_db_median=_median(measures[e][0]),
            beta_change_db_median=_median(measures[e][1]),
            x_step_mps2_median=_median(measures[e][2]),
        )
        for e, (n, a, b) in counts.items()
    ]


def _pick(
    group: Sequence[Case], prefer: Sequence[tuple[str, Any]], height: float
) -> tuple[Case | None, str]:
    """The first trial of ``group`` matching the first satisfiable preference.

    ``prefer``: (description, predicate on a Case) in order; a note says which fallback
    was taken ("" for the first preference).
    """
    if not group:
        return None, f"no finished {height:g} mm trial: case not drawn"
    for k, (what, ok) in enumerate(prefer):
        match = [c for c in group if ok(c)]
        if match:
            if k == 0:
                return match[0], ""
            return match[0], (
                f"fallback: no {height:g} mm trial {prefer[0][0]}; showing "
                f"{match[0].row.trial_id}, {what}"
            )
    return group[
        0
    ], f"fallback: no {height:g} mm trial {prefer[0][0]}; showing {group[0].row.trial_id}"


def pick_fig7_cases(cases: Sequence[Case]) -> list[tuple[str, str, Case | None, str]]:
    """(label, file stem, trial or None, fallback note) for the paper's three cases.

    Case 2 (the paper's 50 mm trial that was not stranded: it crossed) prefers a trial
    that cleared the ridge, then one that did not strand, then any 50 mm trial; Case 3
    prefers a stranded 60 mm trial.
    """
    by_h: dict[float, list[Case]] = {}
    for c in cases:
        by_h.setdefault(c.height_mm, []).append(c)
    cleared = ("that cleared the ridge", lambda c: c.row.summary.cleared)
    not_stranded = ("that did not strand (nor clear)", lambda c: not c.row.summary.stranded)
    stranded = ("that stranded", lambda c: c.row.summary.stranded)
    anything = ("(stranded)", lambda c: True)
    specs = (
        ("Case 1: 0 mm (no obstacle)", "fig7_case1_0mm", 0.0, (("", lambda c: True),)),
        ("Case 2: 50 mm, not stranded", "fig7_case2_50mm", 50.0, (cleared, not_stranded, anything)),
        (
            "Case 3: 60 mm, stranded",
            "fig7_case3_60mm",
            60.0,
            (stranded, ("(not stranded)", lambda c: True)),
        ),
    )
    out = []
    for label, stem, height, prefer in specs:
        case, note = _pick(by_h.get(height, []), prefer, height)
        out.append((label, stem, case, note))
    return out


def load_cases(
    sweep_dir: Path, rows: Sequence[ManifestRow], profile: Profile | None, wavelet: str
) -> tuple[list[Case], list[str]]:
    """Read each finished trial and run the paper's rule offline on it (method ``paper``:
    the paper's two-accelerometer filter).

    Returns the cases and one line per trial that could not be read or analysed (a
    corrupt or truncated file: :class:`detector.io.ReadError`), which is left out.
    """
    from detector.pipeline import detect

    cases, skipped = [], []
    for row in rows:
        if row.summary.status != "ok":
            continue
        try:
            trace = read_trace(sweep_dir / row.summary.file, "mcap", ReadOptions())
            result = detect(trace, method="paper", wavelet=wavelet, mode="offline", profile=profile)
        except ValueError as exc:  # ReadError is a ValueError; so is the pipeline's refusal
            skipped.append(f"{row.trial_id}: {exc}")
            continue
        cases.append(Case(row=row, trace=trace, result=result))
    return cases, skipped


def default_runs(wavelet: str) -> list[RunSpec]:
    """The paper's rule offline (as the paper ran it, and on the gyro-aided filter beside
    it) and every method online."""
    from detector.pipeline import METHODS

    runs = [
        RunSpec(method="paper", wavelet=wavelet, mode="offline", name="paper (offline)"),
        RunSpec(method="paper-gyro", wavelet=wavelet, mode="offline", name="paper-gyro (offline)"),
    ]
    runs += [RunSpec(method=m, wavelet=wavelet, mode="online", name=m) for m in METHODS]
    return runs


def paper_decision(profile: Profile | None, wavelet: str) -> DecisionParams:
    """The rule of method ``paper`` (the paper's two-accelerometer filter) for ``wavelet``:
    the thresholds Table 3 is measured with."""
    from detector.decision.paper_filter import PaperFilter

    pf = profile.paper_filter if profile is not None else PaperFilter()
    return pf.decision_for(wavelet)


def paper_spec(trials: int | None, seed: int) -> SweepSpec:
    """The sweep of the paper's experiment (``trials`` per height; None: 3 at 0 mm, 5 else)."""
    return spec_from_options(
        preset="paper",
        heights_mm=None,
        trials=trials,
        seed=seed,
        orientation="across",
        duration_s=None,  # the full schedule (the paper's layout: not stretched)
    )


def run_replicate(
    out_dir: str | os.PathLike[str],
    *,
    trials: int | None = None,
    seed: int = 0,
    workers: int | None = None,
    profile: Profile | None = None,
    runs: Sequence[RunSpec] | None = None,
    params: ReplicateParams | None = None,
    progress: bool = True,
) -> ReplicateResult:
    """Run (or resume) the paper's experiment into ``out_dir`` and write the report.

    ``runs``: the detectors of the detection table (default :func:`default_runs`).
    Raises UsageError for bad options (as the sweep does).
    """
    p = params or ReplicateParams()
    out = Path(out_dir)
    spec = paper_spec(trials, seed)  # bad options are refused before anything is made
    if workers is not None and workers < 1:
        raise UsageError(f"worker count must be >= 1, got {workers}")
    stack = contextlib.ExitStack()
    try:
        stack.enter_context(new_directory(out))
    except OSError as exc:
        raise UsageError(f"cannot create output directory {out}: {exc.strerror}") from None
    with stack:  # a refusal of the sweep removes the directory just made
        sweep = run_sweep(spec, out / SWEEP_DIR, workers=workers, progress=progress)
    cases, unreadable = load_cases(out / SWEEP_DIR, sweep.rows, profile, p.wavelet)
    figures, fig7, notes = write_figures(out, cases, sweep.rows)
    decision = paper_decision(profile, p.wavelet)
    table3 = measure_table3(cases, decision, p)
    files = [
        TrialFile(
            trial=c.row.trial_id,
            path=out / SWEEP_DIR / c.row.summary.file,
            height_mm=c.height_mm,
            t_contact_s=c.row.summary.t_contact_s,
            stranded=c.row.summary.stranded,
        )
        for c in cases
    ]
    scores = score_files(
        files,
        list(runs) if runs is not None else default_runs(p.wavelet),
        profile=profile,
        progress=progress,
        workers=workers or 1,
    )
    scores = dataclasses.replace(
        scores, skipped=[*unreadable, *scores.skipped], n_files=scores.n_files + len(unreadable)
    )
    result = ReplicateResult(
        out_dir=out,
        report=out / REPORT,
        figures=figures,
        sweep=sweep,
        scores=scores,
        table3=table3,
        cases=cases,
        fig7=fig7,
        notes=notes,
    )

    write_report(result, spec_seed=seed, decision=decision, params=p)
    _write_json(out / SCORES_JSON, result)
    return result


def write_figures(
    out: Path, cases: Sequence[Case], rows: Sequence[ManifestRow]
) -> tuple[list[Path], list[Fig7Case], list[str]]:
    """Fig. 4-7 and the stranding figure; returns the files, the Fig. 7 cases drawn and
    the fallback notes."""
    from detector.pipeline import plot
    from detector.spectral.figures import plot_mother_wavelets

    first: dict[float, Case] = {}
    for c in cases:
        first.setdefault(c.height_mm, c)
    grid = [
        TraceRow(label=f"{h:g} mm", trace=c.trace, t_contact_s=c.row.summary.t_contact_s)
        for h, c in sorted(first.items())
    ]
    figures = []
    if grid:
        figures.append(plot_imu_grid(grid, out / FIG4, columns=FIG4_COLUMNS, title="Fig. 4"))
        figures.append(plot_imu_grid(grid, out / FIG5, columns=FIG5_COLUMNS, title="Fig. 5"))
    figures.append(plot_mother_wavelets(out / FIG6))
    notes, fig7 = [], []
    for label, stem, case, note in pick_fig7_cases(cases):
        if note:
            notes.append(f"Fig. 7 {label}: {note}")
        if case is None:
            continue
        path = out / f"{stem}.png"
        plot(case.result, case.trace, path, t_contact_s=case.row.summary.t_contact_s)
        figures.append(path)
        fig7.append(Fig7Case(label=label, case=case, file=path.name, note=note))
    plot_outcomes(outcome_table(rows), out / STRANDING)
    figures.append(out / STRANDING)
    return figures, fig7, notes


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _write_json(path: Path, result: ReplicateResult) -> None:
    from paddysim.evaluation.force_quality import summarise

    scores = result.scores
    doc = {
        "methods": [s.to_dict() for s in scores.methods],
        "table3": [e.to_dict() for e in result.table3],
        "paper_table3": {k: list(v) for k, v in PAPER_TABLE3.items()},
        "paper_outcomes": {f"{h:g}": v for h, v in PAPER_OUTCOMES.items()},
        "estimation": None
        if scores.estimation is None
        else {
            "summary": summarise(scores.estimation),
            "trials": [q.to_dict() for q in scores.estimation],
        },
        "skipped": scores.skipped,
        "notes": result.notes,
        "provenance": output_provenance(),
    }
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1, default=_finite_or_none))
