"""The ridge calibration's check: stranding per height against the paper's bands, and per
drawn run-up band.

The paper (sec. 2.2) strands none of its trials up to 40 mm, 3 of 5 at 50 mm and all at
60 mm.  The simulator is judged against bands around that (:data:`STRANDING_BANDS`): the
50 mm rate within 0.45-0.75, 30 / 40 mm at most 0.05, 55 mm at least 0.80, 60 mm at least
0.95, and at most one trial in 25 ending neither stranded nor cleared at 30-60 mm.  The
rows come from a sweep's manifest (``paddysim sweep``), so the check reads exactly what a
user's sweep writes.  Heights in mm and run-ups in m at this edge, as the manifest holds
them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from detector.stats import wilson_interval
from paddysim.markdown import md_table
from paddysim.physics.runup import RUN_UP_BANDS_M, run_up_band
from paddysim.sweep.manifest import ManifestRow
from paddysim.sweep.plan import MM_PER_M


@dataclass(frozen=True, kw_only=True)
class StrandingBand:
    """The accepted stranded fraction at one height: ``low <= k / n <= high``."""

    low: float
    high: float

    def holds(self, fraction: float) -> bool:
        """Whether ``fraction`` (0-1) is inside the band."""
        return self.low <= fraction <= self.high

    def text(self) -> str:
        """The band as a reader sees it ("0.45-0.75", "<= 0.05", ">= 0.80")."""
        if self.low <= 0.0:
            return f"<= {self.high:.2f}"
        if self.high >= 1.0:
            return f">= {self.low:.2f}"
        return f"{self.low:.2f}-{self.high:.2f}"


#: The stranded-fraction bands per ridge height (mm) [design: the paper's 0/5 at 30 and
#: 40 mm, 3/5 at 50 mm, 5/5 at 60 mm, with the sampling spread of 5 trials].
STRANDING_BANDS: dict[float, StrandingBand] = {
    30.0: StrandingBand(low=0.0, high=0.05),
    40.0: StrandingBand(low=0.0, high=0.05),
    50.0: StrandingBand(low=0.45, high=0.75),
    55.0: StrandingBand(low=0.80, high=1.0),
    60.0: StrandingBand(low=0.95, high=1.0),
}
#: At most this fraction of the 30-60 mm trials may end neither stranded nor cleared.
MAX_NEITHER_FRACTION = 1.0 / 25.0


@dataclass(frozen=True, kw_only=True)
class RateRow:
    """Stranding of one group of finished trials (a height, or a run-up band)."""

    label: str
    trials: int
    stranded: int
    neither: int
    mean_t_contact_s: float
    mean_speed_mps: float

    @property
    def fraction(self) -> float:
        """Stranded / trials (NaN without trials)."""
        return self.stranded / self.trials if self.trials else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        """The stranded fraction's 95 % Wilson interval."""
        return wilson_interval(self.stranded, self.trials)


def _mean(values: Iterable[float | None]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else float("nan")


def rate_row(label: str, rows: Sequence[ManifestRow]) -> RateRow:
    """The stranding of ``rows`` (finished trials only; failed ones are not counted)."""
    ok = [r.summary for r in rows if r.summary.status == "ok"]
    return RateRow(
        label=label,
        trials=len(ok),
        stranded=sum(s.stranded for s in ok),
        neither=sum(not (s.stranded or s.cleared) for s in ok),
        mean_t_contact_s=_mean(s.t_contact_s for s in ok),
        mean_speed_mps=_mean(s.mean_speed_before_contact_mps for s in ok),
    )


def by_height(rows: Sequence[ManifestRow]) -> list[RateRow]:
    """One :class:`RateRow` per ridge height, ascending (labels in mm)."""
    heights = sorted({r.summary.height_mm for r in rows})
    return [rate_row(f"{h:g}", [r for r in rows if r.summary.height_mm == h]) for h in heights]


def by_run_up_band(rows: Sequence[ManifestRow], height_mm: float) -> list[RateRow]:
    """At ``height_mm``, one :class:`RateRow` per run-up band of :data:`RUN_UP_BANDS_M`
    (labels ``short 0.10-0.33 m``); rows without a recorded run-up are left out."""
    at = [r for r in rows if r.summary.height_mm == height_mm and r.summary.run_up_mm is not None]
    out = []
    for name, (lo, hi) in RUN_UP_BANDS_M.items():
        sel = [r for r in at if run_up_band(r.summary.run_up_mm / MM_PER_M) == name]
        out.append(rate_row(f"{name} {lo:.2f}-{hi:.2f} m", sel))
    return out


@dataclass(frozen=True, kw_only=True)
class Verdict:
    """Which bands hold: per height (mm) and for the neither-count."""

    heights: dict[float, bool]
    neither_ok: bool
    neither: int
    trials: int

    @property
    def all_hold(self) -> bool:
        """Every band holds."""
        return self.neither_ok and all(self.heights.values())


def verdict(rows: Sequence[RateRow]) -> Verdict:
    """Judge per-height rows (labels in mm, from :func:`by_height`) against
    :data:`STRANDING_BANDS` and :data:`MAX_NEITHER_FRACTION` (30-60 mm only)."""
    heights = {}
    neither = trials = 0
    for r in rows:
        h = float(r.label)
        if h in STRANDING_BANDS and r.trials:
            heights[h] = STRANDING_BANDS[h].holds(r.fraction)
        if 30.0 <= h <= 60.0:
            neither += r.neither
            trials += r.trials
    ok = trials > 0 and neither <= MAX_NEITHER_FRACTION * trials
    return Verdict(heights=heights, neither_ok=ok, neither=neither, trials=trials)


def _rate_cells(r: RateRow) -> list[str]:
    lo, hi = r.interval
    frac = "-" if not r.trials else f"{r.fraction:.2f} [{lo:.2f}, {hi:.2f}]"
    speed = "-" if not math.isfinite(r.mean_speed_mps) else f"{r.mean_speed_mps * 1e3:.0f}"
    tc = "-" if not math.isfinite(r.mean_t_contact_s) else f"{r.mean_t_contact_s:.2f}"
    return [f"{r.stranded}/{r.trials}", frac, str(r.neither), tc, speed]


def height_table(rows: Sequence[RateRow]) -> str:
    """Markdown: stranded k/n, fraction with its interval, neither, mean contact time (s),
    mean speed before contact (mm/s), the band and whether it holds, per height."""
    body = []
    for r in rows:
        band = STRANDING_BANDS.get(float(r.label))
        held = "-" if band is None or not r.trials else ("yes" if band.holds(r.fraction) else "no")
        body.append([r.label, *_rate_cells(r), "-" if band is None else band.text(), held])
    header = ["height mm", "stranded", "fraction [95 %]", "neither", "contact s", "mm/s"]
    return md_table([*header, "band", "holds"], body)


def band_table(rows: Sequence[RateRow]) -> str:
    """Markdown: the same columns per run-up band (no band verdict: the paper fixes one
    run-up)."""
    header = ["run-up", "stranded", "fraction [95 %]", "neither", "contact s", "mm/s"]
    return md_table(header, [[r.label, *_rate_cells(r)] for r in rows])
