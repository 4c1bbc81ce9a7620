"""The replicate report comments every disagreement with the paper (issue 28): a height
whose stranding count differs from the paper's, and every false alarm a Fig. 7 figure
shows (a detection outside its trial's hit window)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from detector.decision import Detection
from detector.stats import wilson_interval
from paddysim.evaluation.metrics import ScoringParams
from paddysim.paper import PAPER_OUTCOMES
from paddysim.replicate.report import fig7_comments, stranding_comments, stranding_section
from paddysim.sweep.summary import HeightOutcome


def _outcome(height: float, stranded: int, ok: int = 5) -> HeightOutcome:
    return HeightOutcome(
        height_mm=height,
        trials=ok,
        ok=ok,
        failed=0,
        stranded=stranded,
        cleared=ok - stranded,
        mean_t_contact_s=5.0,
        mean_speed_mps=0.09,
        paper=PAPER_OUTCOMES.get(height),
    )


def test_a_stranding_disagreement_is_commented_with_its_interval() -> None:
    paper_50 = PAPER_OUTCOMES[50.0]
    assert paper_50 is not None and paper_50[0] > 0
    outcomes = [_outcome(0.0, 0), _outcome(40.0, 0), _outcome(50.0, 0), _outcome(60.0, 5)]
    comments = stranding_comments(outcomes)
    lo, hi = wilson_interval(0, 5)
    assert len(comments) == 1 and comments[0].startswith("**Disagrees at 50 mm**")
    assert f"strands 0 of 5 trials, the paper {paper_50[0]} of {paper_50[1]}" in comments[0]
    assert f"[{lo:.2f}, {hi:.2f}]" in comments[0]
    holds = lo <= paper_50[0] / paper_50[1] <= hi
    assert ("may be chance" in comments[0]) == holds
    assert comments[0] in stranding_section(outcomes)


def test_agreeing_heights_get_no_comment() -> None:
    paper = {h: v for h, v in PAPER_OUTCOMES.items() if v is not None}
    outcomes = [_outcome(h, s, n) for h, (s, n) in paper.items()]
    assert stranding_comments(outcomes) == []


def _fig(label: str, t_contact: float | None, detections: list[float]) -> SimpleNamespace:
    t = np.arange(0.0, 24.0, 0.05)
    motor = ((t >= 2.0) & (t < 20.0)).astype(float)
    dets = tuple(Detection(t_collision_s=x, t_decision_s=24.0, strength=-8.5) for x in detections)
    return SimpleNamespace(
        label=label,
        case=SimpleNamespace(
            row=SimpleNamespace(summary=SimpleNamespace(t_contact_s=t_contact)),
            trace=SimpleNamespace(t=t, motor=motor),
            result=SimpleNamespace(detections=dets),
        ),
    )


def test_every_false_alarm_in_a_figure_is_commented() -> None:
    figs = [
        _fig("Case 1: 0 mm", None, [3.5]),
        _fig("Case 2: 50 mm", 5.47, [3.77, 5.5]),  # 1.7 s early, and the hit
        _fig("Case 3: 60 mm", 5.0, [5.2]),  # only the hit
    ]
    comments = fig7_comments(figs, ScoringParams())
    assert len(comments) == 2
    assert "Case 1: 0 mm" in comments[0] and "in a trial without contact" in comments[0]
    assert "1.50 s after the motor start" in comments[0]
    assert "Case 2: 50 mm" in comments[1] and "1.70 s before contact" in comments[1]
    assert "[-0.25, +1] s" in comments[1]
