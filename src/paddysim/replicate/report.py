"""``report.md`` of ``paddysim replicate``: the paper's figures and tables beside the
simulation's, with figures embedded by relative path (Markdown, GitHub flavour)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from detector.decision import DecisionParams, motor_edges
from detector.decision.paper_filter import follow_ratio
from detector.fileio import atomic_path
from detector.stats import wilson_interval
from detector.trace import MOTOR_ON_LEVEL
from paddysim import __version__
from paddysim.evaluation.force_quality import summarise
from paddysim.evaluation.metrics import MethodScore, ScoringParams
from paddysim.markdown import md_table
from paddysim.paper import PAPER_OUTCOMES, PAPER_TABLE3
from paddysim.sweep.summary import HeightOutcome, outcome_table
from paddysim.trial.stamp import output_provenance

#: A measured response counts as "yes" in Table 3 when at least this fraction of the trials
#: shows it [design: a majority; the paper states no criterion].
TABLE3_MAJORITY = 0.5


def _f(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _signed(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:+.{digits}f}"


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def stranding_section(outcomes: Sequence[HeightOutcome]) -> str:
    """The stranding table beside the paper's, and its figure."""
    rows = []
    for o in outcomes:
        paper = PAPER_OUTCOMES.get(o.height_mm, None)
        rows.append(
            (
                f"{o.height_mm:g}",
                f"{o.stranded}/{o.ok}",
                f"{o.cleared}/{o.ok}",
                "not reported" if paper is None else f"{paper[0]}/{paper[1]}",
                _f(o.mean_t_contact_s) if math.isfinite(o.mean_t_contact_s) else "-",
            )
        )
    header = ("height (mm)", "stranded (sim)", "cleared (sim)", "stranded (paper)", "contact (s)")
    comments = stranding_comments(outcomes)
    return (
        "## Stranding (paper sec. 2.2)\n\n"
        "The paper: every crossing succeeds up to 40 mm, 2 of 5 cross at 50 mm, the robot "
        "strands at 60 mm; 55 mm is not reported.\n\n"
        + md_table(header, rows)
        + "\n\n![Stranded fraction per ridge height, simulation and paper](stranding.png)\n"
        + ("".join(f"\n* {c}" for c in comments) + "\n" if comments else "")
    )


def stranding_comments(outcomes: Sequence[HeightOutcome]) -> list[str]:
    """One comment per height where the simulated stranding count differs from the
    paper's: both counts, the simulation's 95 % Wilson interval and whether it holds the
    paper's fraction (with 5 trials per height, only a large difference is evidence)."""
    out = []
    for o in outcomes:
        paper = PAPER_OUTCOMES.get(o.height_mm)
        if paper is None or not o.ok:
            continue
        stranded, trials = paper
        if o.stranded * trials == stranded * o.ok:  # the same fraction
            continue
        lo, hi = wilson_interval(o.stranded, o.ok)
        fraction = stranded / trials
        holds = lo <= fraction <= hi
        more = "more" if o.stranded / o.ok > fraction else "fewer"
        out.append(
            f"**Disagrees at {o.height_mm:g} mm**: the simulation strands {o.stranded} of "
            f"{o.ok} trials, the paper {stranded} of {trials} ({more} strandings here).  The "
            f"simulated fraction's 95 % Wilson interval [{lo:.2f}, {hi:.2f}] "
            + (
                f"holds the paper's {fraction:.2f}: with this few trials the difference "
                "may be chance."
                if holds
                else f"excludes the paper's {fraction:.2f}: the simulated ridge is "
                + ("harder to cross" if more == "more" else "easier to cross")
                + " at this height than the paper's tank was (its soil model is not tuned "
                "on the paper's stranding outcomes)."
            )
        )
    return out


def _motor_edges(trace: Any) -> tuple[np.ndarray, np.ndarray]:
    """The motor edges' times (s) and whether each is a start."""
    if trace.motor is None:
        return np.zeros(0), np.zeros(0, dtype=bool)
    motor = np.asarray(trace.motor, dtype=float)
    idx = np.flatnonzero(np.diff(motor) != 0.0) + 1
    return motor_edges(trace.t, motor), motor[idx] > MOTOR_ON_LEVEL


def fig7_comments(fig7: Sequence[Any], window: ScoringParams) -> list[str]:
    """One comment per detection a Fig. 7 figure shows outside the hit window of its
    trial's contact (a false alarm): when it lies, relative to the contact and to the
    nearest motor edge, and its strength."""
    out = []
    for f in fig7:
        t_c = f.case.row.summary.t_contact_s
        trace = f.case.trace
        edges, starts = _motor_edges(trace)
        for d in f.case.result.detections:
            if t_c is not None and (
                -window.early_tolerance_s <= d.t_collision_s - t_c <= window.late_tolerance_s
            ):
                continue
            if t_c is None:
                where = "in a trial without contact"
            else:
                side = "before" if d.t_collision_s < t_c else "after"
                where = (
                    f"{abs(d.t_collision_s - t_c):.2f} s {side} contact (the hit window is "
                    f"[-{window.early_tolerance_s:g}, +{window.late_tolerance_s:g}] s)"
                )
            edge = ""
            if len(edges):
                k = int(np.argmin(np.abs(edges - d.t_collision_s)))
                dt = d.t_collision_s - float(edges[k])
                kind = "start" if starts[k] else "stop"
                edge = f", {abs(dt):.2f} s {'after' if dt >= 0 else 'before'} the motor {kind}"
            out.append(
                f"**False alarm in {f.label}**: the rule marks a collision at "
                f"{d.t_collision_s:.2f} s, {where}{edge}; peak {d.strength:.1f} dB.  It is "
                "counted as a false alarm in the detection table; the paper's figure shows "
                "none, so this is a disagreement."
            )
    return out


def cell_reason(
    e: Any, column: str, decision: DecisionParams, collision_change_db: float | None = None
) -> str:
    """The measured reason why Table 3 cell (``e.event``, ``column``) disagrees with the
    paper (``column``: "a_x" or "beta"); numbers are medians over the event's trials
    (``collision_change_db``: the collision's median beta change, dB, for comparison)."""
    event = e.event
    if column == "a_x":
        peak = e.accel_peak_db_median
        peak_txt = "no peak" if peak is None or not math.isfinite(peak) else f"{peak:.1f} dB"
        return (
            f"{event}, a_x: the highest 2-8 s band-power peak of a_x near the event is "
            f"{peak_txt} (median of {e.trials} trials) against the rule's "
            f"{decision.accel_peak_db:g} dB, and the measured X' steps by only "
            f"{_f(e.x_step_mps2_median)} m/s^2 across it.  The peak the paper sees is the "
            "change of gravity's -g sin(theta) in X' (a_x follows X' in this filter): where "
            "the robot's resting pitch hardly changes at the event, X' has no step and the "
            "band has no peak."
        )
    change = _f(e.beta_change_db_median, 1)
    if event == "collision":
        return (
            f"collision, beta: its 0-1 s band power changes by {change} dB (median of "
            f"{e.trials} trials) across contact, under the rule's {decision.beta_drop_db:g} "
            "dB: beta multiplies the velocity, which two accelerometers cannot observe, so "
            "the filter has no force to change."
        )
    versus = ""
    if collision_change_db is not None and e.beta_change_db_median is not None:
        larger = e.beta_change_db_median >= collision_change_db
        versus = f" (at the collision: {collision_change_db:.1f} dB" + (
            "; the motor edge changes beta more than the collision does, so no "
            "threshold on the change can say yes at the collision and no here)"
            if larger
            else ")"
        )
    return (
        f"{event}, beta: its 0-1 s band power changes by {change} dB (median of {e.trials} "
        f"trials) across the {event}, at or above the rule's {decision.beta_drop_db:g} dB"
        f"{versus}: the lobe pitching starts or stops with the drive, and beta (a force only "
        "through the unobservable velocity) absorbs every change of the drive's dynamics, "
        "not only a collision; the paper's criterion, which it does not state, must differ "
        "from this literal one."
    )


def table3_section(table3: Sequence[Any], decision: DecisionParams, window: tuple) -> str:
    """Table 3 measured beside the paper's, with a measured reason for every cell that
    disagrees."""
    rows, reasons = [], []
    collision = next((e for e in table3 if e.event == "collision" and e.trials), None)
    collision_change = collision.beta_change_db_median if collision is not None else None
    for e in table3:
        paper_peak, paper_change = PAPER_TABLE3[e.event]
        cells = e.measured()
        if cells is not None:
            peak, change = cells
            agree = "yes" if cells == (paper_peak, paper_change) else "**no**"
            shown = (
                f"{_yes(peak)} ({e.accel_peaks}/{e.trials}; {_db(e.accel_peak_db_median)})",
                f"{_yes(change)} ({e.beta_changes}/{e.trials}; "
                f"{_f(e.beta_change_db_median, 1)} dB)",
            )
            if peak != paper_peak:
                reasons.append(cell_reason(e, "a_x", decision))
            if change != paper_change:
                reasons.append(cell_reason(e, "beta", decision, collision_change))
        else:
            shown, agree = ("no trials", "no trials"), "-"
        rows.append(
            (
                e.event,
                shown[0],
                _yes(paper_peak),
                shown[1],
                _yes(paper_change),
                _f(e.x_step_mps2_median),
                agree,
            )
        )
    header = (
        "event",
        "a_x 2-8 s peaks (sim; median peak)",
        "(paper)",
        "beta 0-1 s changes (sim; median change)",
        "(paper)",
        "X' step (m/s^2)",
        "agrees",
    )
    agreeing = sum(
        c == q
        for e in table3
        if e.measured() is not None
        for c, q in zip(e.measured(), PAPER_TABLE3[e.event], strict=True)
    )
    cells_total = 2 * sum(e.measured() is not None for e in table3)
    text = (
        "## Table 3: trends of the band powers at each event\n\n"
        + md_table(header, rows)
        + f"\n\n{agreeing} of {cells_total} cells agree with the paper.  Measured on every "
        "trial with method `paper` (the paper's two-accelerometer filter: X' and Z' only, "
        "its a_x estimate follows X' as in the paper's Fig. 7(a); the Paul wavelet). "
        f"*a_x peaks*: the 2-8 s band power of a_x has a local maximum of at least "
        f"{decision.accel_peak_db:g} dB (re its variance) from {window[0]:+g} s to "
        f"{window[1]:+g} s around the event; *beta changes*: the mean 0-1 s band power of "
        f"beta over {decision.beta_window_s:g} s after the event differs by at least "
        f"{decision.beta_drop_db:g} dB from the mean over {decision.beta_window_s:g} s "
        f"before it (each window {decision.beta_gap_s:g} s away from the event); *X' step*: "
        "the same windows' change of the mean measured X' (median).  The thresholds are the "
        "decision rule's (the paper gives none); collision = the simulator's first contact. "
        f" 'yes' when at least {TABLE3_MAJORITY:.0%} of the trials show it.\n"
    )
    if reasons:
        text += (
            "\nWhy the disagreeing cells disagree (measured):\n\n"
            + "\n".join(f"* {r}" for r in reasons)
            + "\n"
        )
    return text + FINDING


def _db(x: float | None) -> str:
    if x is None:
        return "-"
    return "no peak" if not math.isfinite(x) else f"{x:.1f} dB"


#: What the paper's collision peak is in this simulator (docs/detector.md, "What the
#: paper's rule detects"); numbers measured there.
FINDING = (
    "\nWhat the rule sees here: the 2-8 s band of the *true* forward acceleration at the IMU "
    "has no peak at motor start, contact or motor stop; the measured X' has them, and they "
    "come from gravity's term -g sin(theta): the robot pitches nose-up as it rides onto the "
    "ridge (X' rises by about 1 m/s^2), and its resting pitch changes at the motor edges. "
    "The rule therefore needs a filter that leaves gravity in a_x (method `paper`); the "
    "gyro-aided filter (method `paper-gyro`, reported beside it) removes it, and its 2-8 s "
    "band is nearly empty at every event.  beta is not a force in either: without a speed "
    "measurement the velocity it multiplies is not observable, so m beta v does not follow "
    "the ridge's force (the last table; docs/detector.md, \"The paper's filter\").\n"
)


def _detection_rows(methods: Sequence[MethodScore]) -> list[tuple[str, ...]]:
    return [
        (
            s.method,
            s.mode,
            _f(s.detection_rate),
            _f(s.false_alarms_per_trial),
            _f(s.false_alarms_per_min),
            _f(s.abs_error_median_s),
            _f(s.abs_error_p95_s),
            _f(s.latency_median_s),
            _f(s.latency_p95_s),
            _f(s.latency_max_s),
            _signed(s.detection_rate_over_clock),
            _signed(s.false_alarms_per_trial_over_clock),
        )
        for s in methods
    ]


def detection_section(methods: Sequence[MethodScore], window: Any) -> str:
    """Every method's scores overall, and its detection rate per height."""
    header = (
        "method",
        "mode",
        "detection rate",
        "FA/trial",
        "FA/min",
        "abs err median (s)",
        "abs err p95 (s)",
        "latency median (s)",
        "latency p95 (s)",
        "latency max (s)",
        "detection rate vs clock",
        "FA/trial vs clock",
    )
    heights = sorted({h for s in methods for h in s.heights})
    per_height = [
        (s.method, *(_f(s.heights[h].detection_rate) if h in s.heights else "-" for h in heights))
        for s in methods
    ]
    return (
        "## Detection\n\n"
        f"Hit: an estimated collision time within [-{window.early_tolerance_s:g}, "
        f"+{window.late_tolerance_s:g}] s of the true contact; every other alarm is a false "
        "alarm (FA/min: per minute of motor-on time).  Latency: decision time - contact.  "
        "*vs clock*: the method's detection rate and FA/trial minus those of the clock "
        "(one alarm a fixed delay after motor start, the detector profile's median contact "
        "delay, sensing nothing) on the same trials.  The profile's delay is the median of "
        "drawn run-ups (0.10-0.80 m); the paper's layout starts every trial at the same "
        "0.30 m, so a clock set to this layout's own contact delay would find most of its "
        "collisions, and this table alone says little about sensing: the detection scores "
        "that do are the held-out tables on drawn run-ups (docs/detector.md).\n\n"
        + md_table(header, _detection_rows(methods))
        + "\n\nDetection rate per ridge height (mm):\n\n"
        + md_table(("method", *(f"{h:g}" for h in heights)), per_height)
        + "\n"
    )


def risk_section(methods: Sequence[MethodScore]) -> str:
    """Stranding-risk quality of the online methods' hits (when the profile has a model)."""
    rated = [s for s in methods if s.risk_trials]
    if not rated:
        return ""
    rows = [
        (
            s.method,
            str(s.risk_trials),
            _f(s.risk_auc),
            _f(s.risk_brier, 3),
            _f(s.heights[50.0].risk_auc) if 50.0 in s.heights else "-",
            _f(s.risk_lead_median_s),
            _f(s.risk_lead_min_s),
        )
        for s in rated
    ]
    header = ("method", "hits rated", "ROC AUC", "Brier", "AUC at 50 mm", "lead median (s)",
              "lead min (s)")  # fmt: skip
    return (
        "## Will it strand? (the paper's open question)\n\n"
        "p_stranded of each hit (the profile's risk model) against the simulator's stranded "
        "flag; lead = when the ground-truth stranding rule fires - when the estimate was "
        "made.\n\n" + md_table(header, rows) + "\n"
    )


def estimation_section(estimation: Sequence[Any] | None) -> str:
    """Estimated collision force m*beta*v against the true ridge force, per height."""
    if not estimation:
        return ""
    summary = summarise(list(estimation))
    rows = [
        (
            key,
            str(v["n_trials"]),
            _f(v["corr_median"]),
            _f(v["lag_median_s"]),
            _f(v["corr_at_lag_median"]),
        )
        for key, v in summary.items()
        if v["n_trials"]
    ]
    header = ("height (mm)", "trials", "corr (median)", "lag (s, median)", "corr at lag")
    return (
        "## Estimated vs true collision force (not measurable in the paper's tank)\n\n"
        "m * beta_hat * v_hat (m = 3.45 kg from the trial metadata) against the ridge's "
        "force on the robot opposing its heading (ground truth); Pearson correlation over "
        "the trace, and the lag (within +-2 s) that maximises it (positive: the estimate "
        "lags).\n\n" + md_table(header, rows) + "\n"
    )


def figures_section(fig7: Sequence[Any], notes: Sequence[str]) -> str:
    """Fig. 4-7 by relative path, with the fallback notes."""
    parts = [
        "## Fig. 4 and Fig. 5: IMU signals, one trial per height\n",
        "![Fig. 4: X', Y', Z' specific force per height](fig4_acceleration.png)\n",
        "![Fig. 5: pitch, roll, yaw rate per height](fig5_angular_rate.png)\n",
        "## Fig. 6: mother wavelets\n",
        "![Fig. 6: Mexican hat, Morlet, Paul](fig6_mother_wavelets.png)\n",
        "## Fig. 7: estimate, scalogram and band-averaged power (Paul)\n",
        "Method `paper` (the paper's two-accelerometer filter).  Panel (a) overlays the "
        "measured X' (grey) and the `a_x` estimate (blue), as the paper's Fig. 7(a) does; "
        "follow = RMS(a_x_hat - X') / RMS(X') of the trial.\n",
    ]
    for f in fig7:
        s = f.case.row.summary
        contact = "no contact" if s.t_contact_s is None else f"contact {s.t_contact_s:.2f} s"
        series = f.case.result.series
        follow = follow_ratio(series["a_x_hat"], series["a_x_meas"])
        parts.append(
            f"**{f.label}** ({f.case.row.trial_id}, {contact}, follow {follow:.3f}, "
            f"{'stranded' if s.stranded else 'not stranded'}"
            f"{', cleared the ridge' if s.cleared else ''})"
            + (f": {f.note}" if f.note else "")
            + f"\n\n![{f.label}]({f.file})\n"
        )
    attached = {f"Fig. 7 {f.label}: {f.note}" for f in fig7}
    parts += [f"*{n}*\n" for n in notes if n not in attached]
    parts += [f"* {c}" for c in fig7_comments(fig7, ScoringParams())]
    return "\n".join(parts)


def provenance_line(provenance: dict[str, Any]) -> str:
    """The report header's provenance: the code, the engine and the physics it ran on."""
    engine = ", ".join(f"{k} {v}" for k, v in provenance["engine"].items())
    commit = provenance["git_commit"] or "not a git checkout"
    return (
        f"Provenance: paddysim {provenance['paddysim']} (git {commit}); engine {engine}; "
        f"physics fingerprint {provenance['physics_fingerprint']}; detector profile trace "
        f"digest {provenance['profile']['trace_digest']}."
    )


def write_report(result: Any, *, spec_seed: int, decision: DecisionParams, params: Any) -> None:
    """Write ``report.md`` for a :class:`paddysim.replicate.run.ReplicateResult`."""
    rows = result.sweep.rows
    ok = sum(r.summary.status == "ok" for r in rows)
    scores = result.scores
    window = ScoringParams()  # replicate scores with the default hit window
    head = (
        "# The paper's tank experiment in the simulator\n\n"
        "Kameyama & Iizuka, *Collision Detection of Small Paddy-Field Robots with Soft "
        "Obstacles Based on Wavelet Analysis of Estimated Collision Force*: ridge heights "
        "0-60 mm, 3 trials at 0 mm and 5 at the others in the paper.\n\n"
        f"This run: {len(rows)} trials ({ok} finished), sweep seed {spec_seed}, paddysim "
        f"{__version__}, wavelet {params.wavelet}, written by `paddysim replicate`.  Raw "
        "numbers: [scores.json](scores.json).\n\n"
        f"{provenance_line(output_provenance())}\n"
    )
    body = [
        head,
        stranding_section(outcome_table(rows)),
        figures_section(result.fig7, result.notes),
        table3_section(result.table3, decision, params.peak_window_s),
        detection_section(scores.methods, window),
        risk_section(scores.methods),
        estimation_section(scores.estimation),
    ]
    if scores.skipped:
        body.append("## Skipped trials\n\n" + "\n".join(f"* {s}" for s in scores.skipped) + "\n")
    with atomic_path(result.report) as tmp:
        tmp.write_text("\n".join(b for b in body if b))
