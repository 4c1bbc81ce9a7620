"""Held-out scoring: every table row (method, wavelet, mode) on the nominal and the
perturbed test trials, and per run-up band."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from tqdm import tqdm

from detector.pipeline import METHODS, WHEEL_METHODS
from detector.profiles import Profile
from detector.spectral.wavelets import DEFAULT_WAVELET, WAVELET_NAMES
from paddysim.evaluation.metrics import MethodScore
from paddysim.physics.runup import RUN_UP_BANDS_M, run_up_band
from paddysim.studies.tuning.scoring import run_method, score
from paddysim.trial.record import TrialRecord

#: (method, wavelet, mode) rows of the held-out tables (the wheel-aware methods have a
#: study and a test block of their own: :mod:`paddysim.studies.tuning.wheel`).
TABLE_ROWS = (
    [("paper", DEFAULT_WAVELET, "offline"), ("paper-gyro", DEFAULT_WAVELET, "offline")]
    + [("paper", w, "online") for w in WAVELET_NAMES]
    + [(m, DEFAULT_WAVELET, "online") for m in METHODS if m != "paper" and m not in WHEEL_METHODS]
)


#: Per run-up band scores of the last :func:`held_out` (key + "/" + band).
BAND_RESULTS: dict[str, MethodScore] = {}


def held_out(
    profile: Profile, test: Sequence[TrialRecord], rows: Sequence[tuple[str, str, str]] = TABLE_ROWS
) -> dict[str, MethodScore]:
    """Every table row (``rows``: method, wavelet, mode) on the nominal and the perturbed
    test trials (per run-up band in :data:`BAND_RESULTS`)."""
    results: dict[str, MethodScore] = {}
    BAND_RESULTS.clear()
    groups = {
        "nominal": [t for t in test if not t.perturbed],
        "perturbed": [t for t in test if t.perturbed],
    }
    for (method, wavelet, mode), (cond, trials) in tqdm(
        list(itertools.product(rows, groups.items())), desc="held-out", unit="row"
    ):
        if trials:
            dets = run_method(trials, profile, method, wavelet, mode)
            key = f"{method}/{wavelet}/{mode}/{cond}"
            results[key] = score(trials, dets, method, wavelet, mode)
            for band in RUN_UP_BANDS_M:
                sel = [k for k, t in enumerate(trials) if run_up_band(t.run_up_m) == band]
                if sel:
                    BAND_RESULTS[f"{key}/{band}"] = score(
                        [trials[k] for k in sel], [dets[k] for k in sel], method, wavelet, mode
                    )
    return results


#: Rows scored on the levers' fresh test block: the chosen paper rule offline and online,
#: the gyro-aided variant and the clock (the null baseline).
LEVER_ROWS = (
    ("paper", DEFAULT_WAVELET, "offline"),
    ("paper", DEFAULT_WAVELET, "online"),
    ("paper-gyro", DEFAULT_WAVELET, "offline"),
    ("clock", DEFAULT_WAVELET, "online"),
)
