"""The tuning's generated docs blocks (Markdown, :func:`paddysim.markdown.md_table`): the
held-out tables, the paper rule's offline timing, the levers' block, the block's
replacement between its markers, and the profile's provenance record."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from detector.decision.band_power import band_powers
from detector.decision.paper_rule import run_filter
from detector.fileio import atomic_path
from detector.pipeline import RULE_METHODS
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET
from paddysim import __version__
from paddysim.evaluation.metrics import MethodScore
from paddysim.markdown import md_table
from paddysim.physics.params import RUN_UP_RANGE_M
from paddysim.physics.runup import RUN_UP_BANDS_M, run_up_band
from paddysim.studies.tuning.held_out import BAND_RESULTS
from paddysim.studies.tuning.scoring import FAILURES, run_method
from paddysim.studies.tuning.trials import IDENT_SPECS, SEED_RANGES
from paddysim.trial.record import TrialRecord

DOCS_BEGIN = "<!-- tune_detector: held-out tables (generated) -->"


DOCS_END = "<!-- tune_detector: end -->"


LEVER_DOCS = (
    "<!-- tune_detector: paper levers (generated) -->",
    "<!-- tune_detector: paper levers end -->",
)


def cell(x: float | None, fmt: str = ".2f") -> str:
    """A table cell: ``x`` formatted by ``fmt``, "-" when undefined."""
    return "-" if x is None else format(x, fmt)


def tables_markdown(
    results: dict[str, MethodScore],
    test: Sequence[TrialRecord],
    markers: tuple[str, str] = (DOCS_BEGIN, DOCS_END),
) -> str:
    """The held-out tables (overall, then detection rate and median latency per height),
    between the docs ``markers`` (begin, end)."""
    n_nom = sum(not t.perturbed for t in test)
    lines = [
        markers[0],
        "",
        f"Test seeds {min(t.seed for t in test)}-{max(t.seed for t in test)} "
        f"({len(test)} trials, {n_nom} nominal, {len(test) - n_nom} perturbed; run-ups drawn "
        f"in {RUN_UP_RANGE_M[0]:.2f}-{RUN_UP_RANGE_M[1]:.2f} m); hit = estimate within "
        "[-0.25, +1.0] s of contact; latency = decision time - contact time of the hits "
        "(offline: the end of the trace).",
        "",
        "Margins over the clock (`clock`: one alarm at motor start + the training trials' "
        "median contact delay, sensing nothing) are on the same trials: a method is worth "
        "its margin.",
        "",
    ]
    rows = []
    for key, s in results.items():
        method, wavelet, mode, cond = key.split("/")
        clock = results.get(f"clock/paul/online/{cond}")
        d_rate = d_fa = None
        if clock is not None and s.detection_rate is not None and clock.detection_rate is not None:
            d_rate = s.detection_rate - clock.detection_rate
        if clock is not None and s.false_alarms_per_trial is not None:
            d_fa = s.false_alarms_per_trial - (clock.false_alarms_per_trial or 0.0)
        rows.append(
            [
                method,
                wavelet if method in RULE_METHODS else "-",
                mode,
                cond,
                str(s.n_trials),
                cell(s.detection_rate),
                cell(s.false_alarms_per_trial),
                f"{cell(s.abs_error_median_s)} s",
                f"{cell(s.latency_median_s)} s",
                f"{cell(s.latency_p95_s)} s",
                cell(d_rate, "+.2f"),
                cell(d_fa, "+.2f"),
            ]
        )
    header = ["method", "wavelet", "mode", "physics", "trials", "detection rate", "FA / trial"]
    header += ["median \\|error\\|", "latency median", "latency p95", "rate - clock"]
    lines.append(md_table([*header, "FA - clock"], rows))
    heights = sorted({t.height_mm for t in test if t.height_mm > 0})
    lines += [
        "",
        "Per height: detection rate / median latency (s); 0 mm: false alarms per trial.",
        "",
    ]
    rows = []
    for key, s in results.items():
        method, wavelet, mode, cond = key.split("/")
        zero = s.heights.get(0.0)
        cells = []
        for h in heights:
            hs = s.heights.get(float(h))
            per = f"{cell(hs.detection_rate)} / {cell(hs.latency_median_s, '.1f')}" if hs else "-"
            cells.append("-" if hs is None else per)
        name = f"{method}/{wavelet}" if method in RULE_METHODS else method
        fa = cell(zero.false_alarms_per_trial) if zero else "-"
        rows.append([name, mode, cond, fa, *cells])
    header = ["method", "mode", "physics", "0 mm FA", *(f"{h:g} mm" for h in heights)]
    lines.append(md_table(header, rows))
    lines += run_up_band_lines(results, test)
    if FAILURES:
        lines += ["", "Detector failures on test trials (diverged EKF, scored as misses): "]
        lines += [f"{m} on {t}" for m, t in sorted(set(FAILURES))]
    lines += ["", markers[1]]
    return "\n".join(lines)


def run_up_band_lines(results: dict[str, MethodScore], test: Sequence[TrialRecord]) -> list[str]:
    """The per run-up band table: detection rate, FA / trial and median latency (s)."""
    counts = {b: sum(run_up_band(t.run_up_m) == b for t in test) for b in RUN_UP_BANDS_M}
    bands = [f"{b} {lo:.2f}-{hi:.2f} m ({counts[b]})" for b, (lo, hi) in RUN_UP_BANDS_M.items()]
    rows = []
    for key in results:
        method, wavelet, mode, cond = key.split("/")
        cells = []
        for b in RUN_UP_BANDS_M:
            bs = BAND_RESULTS.get(f"{key}/{b}")
            cells.append(
                "-"
                if bs is None
                else f"{cell(bs.detection_rate)} / {cell(bs.false_alarms_per_trial)} / "
                f"{cell(bs.latency_median_s, '.2f')}"
            )
        name = f"{method}/{wavelet}" if method in RULE_METHODS else method
        rows.append([name, mode, cond, *cells])
    return [
        "",
        "Per run-up band (front of the robot to the ridge, trials in the band): detection rate "
        "/ FA per trial / median latency (s).",
        "",
        md_table(["method", "mode", "physics", *bands], rows),
    ]


def nearest_band_peak(tr: TrialRecord, profile: Profile) -> tuple[float, float]:
    """Offset (s) of the 2-8 s a_x band-power peak nearest to contact, and its height (dB),
    whatever the rule's thresholds (why the rule's timing cannot be better than this)."""
    d = profile.paper_filter.decision_for(DEFAULT_WAVELET)
    try:
        est = run_filter(tr.imu, profile.paper_filter.model, use_gyro=False)
        db = band_powers(
            est.a_x, est.beta, tr.imu.dt, wavelet=DEFAULT_WAVELET, decision=d, u=tr.imu.motor
        ).rule_db
    except ValueError:  # a diverged filter
        return math.nan, math.nan
    peaks, _ = find_peaks(db)
    if peaks.size == 0:
        return math.nan, math.nan
    k = peaks[np.argmin(np.abs(tr.imu.t[peaks] - tr.t_contact_s))]
    return float(tr.imu.t[k] - tr.t_contact_s), float(db[k])


def offline_timing_markdown(profile: Profile, test: Sequence[TrialRecord]) -> str:
    """The paper's offline collision time against contact, per height.

    Per trial with contact the detection nearest to contact within +-2 s (``found``);
    error = estimate - contact time.  Beside it, where the 2-8 s band peak nearest to
    contact lies (median and 10-90 % range) and how high it is, against the threshold."""
    thr = profile.paper_filter.decision_for(DEFAULT_WAVELET).accel_peak_db
    lines = [
        "",
        "The paper's rule offline (Paul), timing per height on the same test trials: found = a "
        "detection within +-2 s of contact; error = estimate - contact; band peak = the 2-8 s "
        f"a_x band-power peak nearest to contact (offset median [10 %, 90 %], height median; "
        f"the rule's threshold is {thr:g} dB).",
        "",
    ]
    rows = []
    for perturbed in (False, True):
        trials = [t for t in test if t.perturbed == perturbed and t.t_contact_s is not None]
        dets = run_method(trials, profile, "paper", DEFAULT_WAVELET, "offline")
        for h in sorted({t.height_mm for t in trials}):
            errs, peaks = [], []
            for tr, d in zip(trials, dets, strict=True):
                if tr.height_mm != h:
                    continue
                peaks.append(nearest_band_peak(tr, profile))
                near = [x.t_collision_s - tr.t_contact_s for x in d]
                near = [e for e in near if abs(e) <= 2.0]
                if near:
                    errs.append(min(near, key=abs))
            e, pk = np.array(errs), np.array(peaks)
            off = pk[:, 0][np.isfinite(pk[:, 0])]
            rows.append(
                [
                    f"{h:g} mm",
                    "perturbed" if perturbed else "nominal",
                    f"{len(errs)}/{len(pk)}",
                    f"{cell(float(np.median(e)) if e.size else None)} s",
                    f"{cell(float(np.max(np.abs(e))) if e.size else None)} s",
                    f"{int(np.sum(np.abs(e) <= 0.25))}/{len(pk)}",
                    f"{cell(float(np.median(off)) if off.size else None, '+.2f')} "
                    f"[{cell(float(np.percentile(off, 10)) if off.size else None, '+.1f')}, "
                    f"{cell(float(np.percentile(off, 90)) if off.size else None, '+.1f')}] s",
                    f"{cell(float(np.nanmedian(pk[:, 1])) if off.size else None, '.1f')} dB",
                ]
            )
    header = ["height", "physics", "found", "median error", "max \\|error\\|"]
    header += ["within 0.25 s", "band peak offset", "band peak height"]
    lines.append(md_table(header, rows))
    return "\n".join(lines)


def levers_markdown(record: dict, results: dict[str, MethodScore], profile, test) -> str:
    """The levers' generated block: training / validation scores of every candidate, the
    choice, then the held-out tables of the chosen rule on the fresh test block."""
    lines = [
        LEVER_DOCS[0],
        "",
        f"Candidates tuned on the {record['training_trials']} training trials, chosen on the "
        f"{record['validation_trials']} validation trials by the tuner's objective (detection "
        "rate - FA/trial - 0.5 x mean |error|); the paper's rule offline, Paul.",
        "",
    ]
    rows = []
    for name, c in record["candidates"].items():
        r, v = c["rule"], c["validation"]
        guard = f"coi x {r['coi_margin']:g}" if r["guard"] == "coi" else f"fixed {r['guard_s']:g} s"
        edge = (
            f"{r['edge_peak_db']:g} dB / {r['edge_drop_db']:g} dB within {r['edge_window_s']:g} s"
            if r["edge_window_s"] > 0
            else "-"
        )
        rows.append(
            [
                f"{name}{' (chosen)' if name == record['chosen'] else ''}",
                guard,
                edge,
                f"{r['accel_peak_db']:g} dB / {r['beta_drop_db']:g} dB",
                f"{c['training']['objective']:+.3f}",
                f"{v['objective']:+.3f}",
                cell(v["detection_rate"]),
                cell(v["false_alarms_per_trial"]),
                f"{cell(v['abs_error_median_s'])} s",
            ]
        )
    header = ["candidate", "guard", "edge thresholds", "free thresholds", "training objective"]
    header += ["validation objective", "validation rate", "validation FA / trial"]
    lines.append(md_table([*header, "validation median \\|error\\|"], rows))
    block = tables_markdown(results, test, markers=("", ""))
    timing = offline_timing_markdown(profile, test)
    lines += ["", block.strip(), timing, "", LEVER_DOCS[1]]
    return "\n".join(lines)


def write_docs(
    path: Path,
    block: str,
    markers: tuple[str, str] = (DOCS_BEGIN, DOCS_END),
    heading: str = "Held-out scores (generated by experiments/tune_detector.py)",
) -> None:
    """Replace the generated block between ``markers`` in ``path`` (append it under
    ``heading`` when absent)."""
    begin, end = markers
    text = path.read_text()
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip("\n") + f"\n\n## {heading}\n\n" + block + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def provenance(sets, fit, record, results, fingerprint: str) -> dict:
    """The profile's provenance record."""
    return {
        "method": "experiments/tune_detector.py",
        "paddysim_version": __version__,
        "physics_fingerprint": fingerprint,
        "seed_ranges": {k: list(v) for k, v in SEED_RANGES.items()},
        "identification": {
            "seeds": [s.seed for s in IDENT_SPECS],
            "height_mm": 0,
            "fitted": list(fit.fitted),
            "nis_mean": fit.nis_mean,
            "use_gyro": True,
        },
        "sets": {
            name: {
                "trials": len(specs),
                "perturbed": sum(s.perturbed for s in specs),
                "seeds": [min(s.seed for s in specs), max(s.seed for s in specs)],
            }
            for name, specs in sets.items()
        },
        "logistic": record,
        "objective": "paper and baselines: detection rate - FA/trial - 0.5 x mean |timing "
        "error| (training); logistic: rate - 3 FA/trial - latency excess over 0.5 s median "
        "/ 1.0 s p95 (validation)",
        "held_out": {"scores": {k: v.to_dict() for k, v in results.items()}},
    }
